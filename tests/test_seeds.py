"""The committed seeds (`results/seeds/seed_N/`) are what the default command made.

Each seed's files must be those of `python -m agents.train --workdir=DIR --seed=N` with no
other flag: its config is the default recipe's, its `best.safetensors` is the first evaluated
actor that passed the gate (`eval.csv`), and the gate's walk and run checks, rerun on it, pass;
on the CPU that made the seed they give the very table its sidecar recorded.
"""

import csv
import json
import os
import re

import pytest

from agents.experiments import gate, report
from agents.training import options

SEEDS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'results',
                     'seeds')
SEED_DIRS = sorted(name for name in os.listdir(SEEDS) if re.fullmatch(r'seed_\d+', name))
MACHINE_PATH = re.compile(r'/(work|tmp|home|root)/')


def _read(seed_dir, name):
  with open(os.path.join(SEEDS, seed_dir, name)) as f:
    return f.read()


def _sidecar(seed_dir):
  return json.loads(_read(seed_dir, 'best.json'))


def test_the_committed_seeds_are_seeds_0_1_2():
  # The recipe is done when all three pass.
  assert SEED_DIRS == ['seed_0', 'seed_1', 'seed_2']


@pytest.mark.parametrize('seed_dir', SEED_DIRS)
def test_a_seed_was_made_by_the_default_command(seed_dir):
  seed = int(seed_dir.split('_')[1])
  default_command = options.RunOptions(**options.RECIPES['default'], seed=seed)
  for config in (_sidecar(seed_dir)['config'], json.loads(_read(seed_dir, 'config.json'))):
    assert options.from_recorded(config) == default_command


@pytest.mark.parametrize('seed_dir', SEED_DIRS)
def test_a_seeds_best_policy_is_its_first_gate_pass(seed_dir):
  sidecar = _sidecar(seed_dir)
  steps = sidecar['time_to_gate']['steps']
  assert 0 < steps <= sidecar['config']['total_steps']
  rows = list(csv.DictReader(_read(seed_dir, 'eval.csv').splitlines()))
  passes = [row for row in rows if row['gate'] == 'pass']
  assert passes and int(passes[0]['step']) == steps
  assert all(row['gate'].startswith('fail') for row in rows if int(row['step']) < steps)
  assert int(passes[0]['time_to_gate_s']) == sidecar['time_to_gate']['wall_s']
  results = [line.split(' | ')[2] for line in sidecar['gate'].splitlines()[2:]]
  assert len(results) == 6 and set(results) == {'pass'}


@pytest.mark.parametrize('seed_dir', SEED_DIRS)
def test_a_seeds_files_name_no_machine_path(seed_dir):
  for name in ('best.json', 'config.json', 'eval.csv', 'log.csv'):
    assert not MACHINE_PATH.search(_read(seed_dir, name)), name


@pytest.mark.parametrize('seed_dir', SEED_DIRS)
def test_a_seeds_best_policy_walks_and_runs_as_its_sidecar_says(seed_dir):
  checks, passed = gate.evaluate(os.path.join(SEEDS, seed_dir, 'best.safetensors'), workers=1,
                                 stages=('steady',))
  assert passed, gate.table(checks)
  rerun = gate.table(checks).splitlines()
  recorded = _sidecar(seed_dir)['gate'].splitlines()[:len(rerun)]
  # The check, start and verdict columns hold on any CPU; the distances and speeds repeat
  # exactly only on the CPU that made the seed, which its report names (README, Set-up).
  assert [row.split(' | ')[:3] for row in rerun] == [row.split(' | ')[:3] for row in recorded]
  if report.cpu_line() in _read(seed_dir, os.path.join('report', 'summary.md')):
    assert rerun == recorded
