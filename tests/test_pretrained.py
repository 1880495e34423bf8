"""The shipped policy walks 30 m at ω_v = 0 and runs 30 m at ω_v = 2.5 (short, deterministic)."""

import os

import pytest

from agents import policy
from agents.experiments import trials

POLICY = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'agents',
                      'pretrained', 'policy.safetensors')


@pytest.fixture(scope='module')
def shipped():
  return policy.load(POLICY)


def thirty_metres(shipped, omega_v):
  trial = trials.Trial('command', {'omega_v': omega_v}, distance=30.0, time_limit=60.0)
  row, trace = trials.run_trial(trial, shipped)
  return trials.measure(row, trace, skip=2.0)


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
