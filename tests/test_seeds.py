"""The committed seeds of each recipe are what its bare command made.

Each seed's files must be those of `python -m agents.train --workdir=DIR --seed=N` with no
other flag but its `--recipe`: its config is the recipe's, its `best.safetensors` is the first
evaluated actor that passed the gate (`eval.csv`), and the gate's walk and run checks, rerun on
it, pass; on the CPU that made the seed they give the very table its sidecar recorded.
"""

import csv
import json
import os
import re

import pytest

from agents.experiments import gate, report
from agents.records import machine
from agents.training import options

RESULTS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'results')
# Each recipe's committed seeds, by seed: the default's are the trials of the study that made
# it the default (each ended at its first gate pass, a run option that changes no number).
SEEDS = {
    'default': {
        **{seed: f'studies/time_to_gate_confirm/lr_1e-3-seed{seed}' for seed in (0, 1, 2)},
        **{seed: f'studies/time_to_gate_heldout/lr_1e-3-seed{seed}' for seed in (3, 4)}},
    'lp3_at_600k': {seed: f'seeds_lp3_at_600k/seed_{seed}' for seed in (0, 1, 2)},
}
SEED_DIRS = [(recipe, seed, folder) for recipe, seeds in SEEDS.items()
             for seed, folder in seeds.items()]
FOLDERS = [folder for _, _, folder in SEED_DIRS]
IDS = [f'{recipe}-seed{seed}' for recipe, seed, _ in SEED_DIRS]
MACHINE_PATH = re.compile(r'/(work|tmp|home|root)/')


def _read(folder, name):
  with open(os.path.join(RESULTS, folder, name)) as f:
    return f.read()


def _sidecar(folder):
  return json.loads(_read(folder, 'best.json'))


def test_the_committed_seeds_are_every_seed_of_each_recipe():
  # Every seed folder beside them is one of SEEDS, and each holds its best policy.
  listed = {os.path.join(RESULTS, folder) for folder in FOLDERS}
  for parent in {os.path.dirname(folder) for folder in listed}:
    present = {os.path.join(parent, name) for name in os.listdir(parent)
               if re.search(r'seed_?\d+$', name)}
    assert present == {folder for folder in listed if os.path.dirname(folder) == parent}
  for folder in listed:
    assert os.path.isfile(os.path.join(folder, 'best.safetensors')), folder


@pytest.mark.parametrize('recipe, seed, folder', SEED_DIRS, ids=IDS)
def test_a_seed_was_made_by_its_recipes_bare_command(recipe, seed, folder):
  bare_command = options.RunOptions(**{**options.recipe(recipe), 'seed': seed})
  for config in (_sidecar(folder)['config'], json.loads(_read(folder, 'config.json'))):
    assert options.from_recorded(config) == bare_command


@pytest.mark.parametrize('folder', FOLDERS, ids=IDS)
def test_a_seeds_best_policy_is_its_first_gate_pass(folder):
  sidecar = _sidecar(folder)
  steps = sidecar['time_to_gate']['steps']
  assert 0 < steps <= sidecar['config']['total_steps']
  rows = list(csv.DictReader(_read(folder, 'eval.csv').splitlines()))
  passes = [row for row in rows if row['gate'] == 'pass']
  assert passes and int(passes[0]['step']) == steps
  assert all(row['gate'].startswith('fail') for row in rows if int(row['step']) < steps)
  assert int(passes[0]['time_to_gate_s']) == sidecar['time_to_gate']['wall_s']
  results = [line.split(' | ')[2] for line in sidecar['gate'].splitlines()[2:]]
  assert len(results) == 6 and set(results) == {'pass'}


@pytest.mark.parametrize('folder', FOLDERS, ids=IDS)
def test_a_seeds_files_name_no_machine_path(folder):
  for name in ('best.json', 'config.json', 'eval.csv', 'log.csv'):
    assert not MACHINE_PATH.search(_read(folder, name)), name


@pytest.mark.parametrize('folder', FOLDERS, ids=IDS)
def test_a_seeds_best_policy_walks_and_runs_as_its_sidecar_says(folder):
  checks, passed = gate.evaluate(os.path.join(RESULTS, folder, 'best.safetensors'), workers=1,
                                 stages=('steady',))
  assert passed, gate.table(checks)
  rerun = gate.table(checks).splitlines()
  recorded = _sidecar(folder)['gate'].splitlines()[:len(rerun)]
  # The check, start and verdict columns hold on any CPU; the distances and speeds repeat
  # exactly only on the CPU that made the seed (README, Set-up).
  assert [row.split(' | ')[:3] for row in rerun] == [row.split(' | ')[:3] for row in recorded]
  if _made_here(folder):
    assert rerun == recorded


def _made_here(folder):
  """Whether this machine's CPU made the seed: its sidecar's one CPU, or (written before
  sidecars named them) the CPU of its report."""
  cpus = _sidecar(folder).get('cpus')
  if cpus is not None:
    return cpus == [machine.cpu()]
  return report.cpu_line() in _read(folder, os.path.join('report', 'summary.md'))
