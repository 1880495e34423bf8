"""The shipped policy is the committed seed that the shipping rule ranks first among those with a
report (the seeds of --recipe=lp3_at_600k), and it walks 30 m at ω_v = 0 and runs 30 m at
ω_v = 2.5 (short, deterministic)."""

import csv
import json
import os

import pytest

from agents import policy
from agents.experiments import trial_runner
from agents.training import options

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
POLICY = os.path.join(ROOT, 'agents', 'pretrained', 'policy.safetensors')
SEEDS = os.path.join(ROOT, 'results', 'seeds_lp3_at_600k')


def _rows(path):
  with open(path, newline='') as f:
    return list(csv.DictReader(f))


def shipping_rank(report):
  """The shipping rule's key (smaller ranks first) of a policy's report folder: the fewest falls
  in the sweep, then the most noise successes, then the largest steps crossed (walk + run), then
  the fewest steps to converge in walk→run and run→walk. More robustness is always better."""
  falls = sum(int(r['fell']) for r in _rows(os.path.join(report, 'sweep', 'sweep.csv')))
  noise = sum(int(r['successes']) for r in _rows(os.path.join(report, 'noise', 'noise.csv')))
  steps = sum(int(r['largest_step_mm'])
              for r in _rows(os.path.join(report, 'steps', 'steps_summary.csv')))
  converge = sum(int(r['steps_to_converge'])
                 for r in _rows(os.path.join(report, 'transition', 'transition_summary.csv'))
                 if r['profile'] in ('walk_to_run', 'run_to_walk'))
  return falls, -noise, -steps, converge


def test_the_shipped_policy_is_the_seed_that_the_shipping_rule_ranks_first():
  seeds = sorted(os.listdir(SEEDS))
  with open(POLICY, 'rb') as f:
    shipped = f.read()
  same = [s for s in seeds
          if open(os.path.join(SEEDS, s, 'best.safetensors'), 'rb').read() == shipped]
  assert len(same) == 1, 'the shipped policy is no committed seed\'s best.safetensors'
  best = min(seeds, key=lambda s: shipping_rank(os.path.join(SEEDS, s, 'report')))
  assert same == [best]
  with open(policy.sidecar_path(POLICY)) as f:
    sidecar = json.load(f)
  with open(os.path.join(SEEDS, best, 'best.json')) as f:
    assert sidecar == json.load(f)
  assert sidecar['time_to_gate']['steps'] > 0
  # A from-scratch bare command of its recipe, at its seed.
  assert options.from_recorded(sidecar['config']) == options.RunOptions(
      **{**options.recipe('lp3_at_600k'), 'seed': int(best[5:])})


@pytest.fixture(scope='module')
def shipped():
  return policy.load(POLICY)


def thirty_metres(shipped, omega_v):
  trial = trial_runner.Trial('command', {'omega_v': omega_v}, distance=30.0, time_limit=60.0)
  row, trace = trial_runner.run_trial(trial, shipped)
  return trial_runner.measure(row, trace, skip=2.0)


def test_the_shipped_policy_walks_30_m_at_omega_v_0(shipped):
  result = thirty_metres(shipped, 0.0)
  assert result['reached'] and not result['fell']
  # Periodic double stance and no flight; about the paper's 0.51 m/s.
  assert result['gait'] == 'walk' and result['f_ratio'] == 0.0
  assert 0.3 <= result['mean_speed'] <= 0.8


def test_the_shipped_policy_runs_30_m_at_omega_v_2_5(shipped):
  result = thirty_metres(shipped, 2.5)
  assert result['reached'] and not result['fell']
  assert result['gait'] == 'run' and result['mean_speed'] >= 1.8
