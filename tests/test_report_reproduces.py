"""On the dependency set of `constraints.txt`, the shipped report reproduces: the installed
versions are those its summary names, and on the CPU it names, sweep trials rerun give its
`sweep.csv` rows exactly."""

import csv
import os

import pytest

from agents import rollout
from agents.experiments import report

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
REPORT = os.path.join(ROOT, 'results', 'report')
POLICY = 'agents/pretrained/policy.safetensors'  # as the report names it, from the repository root
COMMANDS = ('0', '0.5', '1', '1.5', '2', '2.5')  # ω_v of the rows rerun, as sweep.csv writes them


def read_rows(path):
  with open(path, newline='') as f:
    return {row['omega_v']: row for row in csv.DictReader(f)}


def shipped_summary():
  with open(os.path.join(REPORT, 'summary.md')) as f:
    return f.read()


def test_the_installed_versions_are_those_of_the_shipped_report():
  line = report.software_line(report.software_versions())
  assert line in shipped_summary(), (
      f'installed: "{line}", not the shipped report\'s; install with -c constraints.txt, or '
      'regenerate the report (README, Set-up)')


def test_the_cpu_line_names_the_model_and_torchs_vector_extension(tmp_path):
  cpuinfo = tmp_path / 'cpuinfo'
  cpuinfo.write_text('processor\t: 0\nmodel name\t: Some CPU @ 2.0GHz\nflags\t\t: fpu\n')
  assert report.cpu_line(str(cpuinfo)).startswith('CPU: Some CPU @ 2.0GHz, torch kernels ')
  assert report.cpu_line(str(tmp_path / 'none')).startswith('CPU: ')
  assert report.cpu_line().split(', torch kernels ')[1].rstrip('.')  # DEFAULT, AVX2, AVX512, …


def test_sweep_rows_rerun_equal_the_shipped_sweep_csv(tmp_path, monkeypatch):
  here = report.cpu_line()
  if here not in shipped_summary():
    pytest.skip(f'the shipped report was made on another CPU ("{here}" here): float32 sums '
                'round otherwise, so its trials repeat exactly only there (README, Set-up)')
  monkeypatch.chdir(ROOT)
  rollout.run(rollout.defaults(experiment='sweep', policy=POLICY, out=str(tmp_path),
                               omega_min=0.0, omega_max=2.5, omega_step=0.5))
  rerun = read_rows(tmp_path / 'sweep.csv')
  shipped = read_rows(os.path.join(REPORT, 'sweep', 'sweep.csv'))
  assert list(rerun) == list(COMMANDS)
  for omega_v in COMMANDS:
    assert rerun[omega_v] == shipped[omega_v], f'ω_v = {omega_v}'
