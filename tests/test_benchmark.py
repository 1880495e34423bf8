"""The benchmark: its reading of a run's own logs (the pauses at its evaluations), and its
printout."""

import csv
import os
import subprocess
import sys

import pytest
import torch

from agents import benchmark
from agents.learner.actor_worker import Updates
from agents.learner.crossq import WARMUP_UPDATES, CrossQ

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def write_run(folder, pause_at, pause_s, episodes=40, steps_per_episode=100, rate=200.0):
  """log.csv of `episodes` episodes at `rate` steps/s, where the episode after the one that
  ends at step `pause_at` starts `pause_s` late; eval.csv evaluates at `pause_at`."""
  wall, rows = 0.0, []
  for episode in range(1, episodes + 1):
    step = episode * steps_per_episode
    wall += steps_per_episode / rate + (pause_s if step - steps_per_episode == pause_at else 0)
    rows.append(dict(step=step, wall_s=wall))
  with open(os.path.join(folder, 'log.csv'), 'w', newline='') as f:
    writer = csv.DictWriter(f, ['step', 'wall_s'])
    writer.writeheader()
    writer.writerows(rows)
  with open(os.path.join(folder, 'eval.csv'), 'w', newline='') as f:
    writer = csv.DictWriter(f, ['step', 'omega_v'])
    writer.writeheader()
    writer.writerows([dict(step=pause_at, omega_v=w) for w in (0.0, 1.0, 2.5)])
  return wall


def test_an_evaluation_pause_is_the_extra_time_of_the_next_episode(tmp_path):
  wall = write_run(tmp_path, pause_at=3000, pause_s=12.5)
  pauses, wall_s = benchmark.evaluation_pauses(str(tmp_path))
  assert pauses == [pytest.approx(12.5)]
  assert wall_s == pytest.approx(wall)


def test_evaluations_without_20_episodes_before_them_are_not_measured(tmp_path):
  write_run(tmp_path, pause_at=1000, pause_s=12.5)
  assert benchmark.evaluation_pauses(str(tmp_path))[0] == []


def test_the_binary_reports_a_run_and_refuses_a_folder_without_logs(tmp_path):
  write_run(tmp_path, pause_at=3000, pause_s=12.5)
  command = [sys.executable, '-m', 'agents.benchmark']
  done = subprocess.run(command + [f'--run={tmp_path}'], cwd=ROOT, capture_output=True,
                        text=True, check=True)
  assert '1 evaluations paused training for 12 s' in done.stdout
  empty = tmp_path / 'empty'
  empty.mkdir()
  done = subprocess.run(command + [f'--run={empty}'], cwd=ROOT, capture_output=True, text=True)
  assert done.returncode == 2
  assert done.stderr.strip() == (f'agents.benchmark: {empty} has no log.csv: pass a training '
                                 'work folder')


def test_the_binary_prints_every_measure_and_the_share_outside_the_updates():
  """The measuring path with its measurements stubbed: the flags, the lines and the share."""
  code = """
import sys
from absl import app
from agents import benchmark as b
b.this_agent_rate = lambda updates, with_worker, agent=None: 400.0
b.stable_baselines3_rates = lambda updates, threads: {1: 100.0, 2: 80.0}
b.collector_step_ms = lambda steps: 0.5
b.replay_sample_ms = lambda draws: 0.1
b.end_to_end_rate = lambda steps, collector, actor_gradients, lp3=False, recipe='paper': 300.0
b.recipe_agent = lambda **overrides: None
b.crossq_agent = lambda: None
b.define_flags()
sys.argv = ['benchmark', '--threads=2', '--updates=10']
app.run(b.main)
"""
  done = subprocess.run([sys.executable, '-c', code], cwd=ROOT, capture_output=True, text=True,
                        check=True)
  assert 'torch threads: 2' in done.stdout
  assert 'ratio this / sb3:           4.00 inline, 4.00 with the actor worker' in done.stdout
  assert 'default recipe, LP3:       300.0 steps/s; outside the updates: 25%' in done.stdout
  assert "  with CrossQ's critics:         400.0 updates/s (2.50 ms/update, one process)" \
      in done.stdout
  assert '  with layer-normed critics:    400.0 updates/s (2.50 ms/update)' in done.stdout


def test_interleaved_rounds_measure_every_learner_once_a_round_at_its_threads(monkeypatch):
  calls = []

  def rate(updates, with_worker, agent=None):
    calls.append((agent, with_worker, torch.get_num_threads()))
    return 1000.0 / len(calls)  # ms an update: the call's number

  monkeypatch.setattr(benchmark, 'this_agent_rate', rate)
  monkeypatch.setattr(benchmark, 'recipe_agent', lambda **overrides: ('recipe', overrides))
  monkeypatch.setattr(benchmark, 'crossq_agent', lambda: 'crossq')
  torch.set_num_threads(2)
  times = benchmark.interleaved_update_ms(rounds=2, updates=10, threads=1)
  assert torch.get_num_threads() == 1  # left at the learners' count
  assert calls[:5] == [(None, True, 1), (('recipe', {}), True, 1),
                       (('recipe', {'critic_layer_norm': True}), True, 1),
                       ('crossq', False, 1), ('crossq', False, 2)]
  assert calls[5:] == calls[:5]  # the second round, in the same order
  assert list(times.values()) == [[1.0, 6.0], [2.0, 7.0], [3.0, 8.0], [4.0, 9.0], [5.0, 10.0]]
  with pytest.raises(ValueError, match='--rounds and --updates take counts of 1 or more'):
    benchmark.interleaved_update_ms(rounds=-1, updates=10, threads=1)


def test_the_learners_it_measures_are_the_recipes_and_update():
  g = torch.Generator().manual_seed(0)
  data = (torch.randn(256, benchmark.OBS, generator=g),
          torch.rand(256, benchmark.ACT, generator=g) * 2 - 1, torch.randn(256, generator=g),
          torch.randn(256, benchmark.OBS, generator=g), torch.ones(256))
  recipe, layer_norm, cross = (benchmark.recipe_agent(),
                               benchmark.recipe_agent(critic_layer_norm=True),
                               benchmark.crossq_agent())
  assert recipe.symmetry_loss_weight > 0 and recipe.actor_average is not None
  assert layer_norm.critic.layer_norm and isinstance(cross, CrossQ)
  assert all(int(n.passes) == WARMUP_UPDATES for n in cross.critic.norms)  # renormalising
  for agent in (recipe, layer_norm, cross):
    before = agent.params.data.clone()
    Updates(agent).update(*data)
    assert not torch.equal(agent.params.data, before)
