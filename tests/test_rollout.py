"""The rollout experiments end to end on tiny settings with the built-in policies."""

import csv
import os
import subprocess
import sys
import types

import numpy as np
import pytest

from agents import policy, rollout
from agents.experiments import trial_runner
from agents.learner.sac import Actor
from agents.records import csv_log

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TINY = dict(omega_max=0.01, omega_step=0.01, distance=1.0, time_limit=1.5, trials=1,
            step_max_mm=1, duration=1.0, skip=0.2, workers=2)


def run(experiment, out, policy_path='zero', **overrides):
  return rollout.run(rollout.defaults(experiment=experiment, policy=policy_path, out=str(out),
                                      **{**TINY, **overrides}))


def columns(path):
  with open(path) as f:
    return next(csv.reader(f))


def assert_png(path):
  with open(path, 'rb') as f:
    assert f.read(8) == b'\x89PNG\r\n\x1a\n'
  assert os.path.getsize(path) > 5000  # a drawn figure, not an empty canvas


def test_report_writes_every_experiment_with_the_promised_columns(tmp_path):
  out = tmp_path / 'report'
  run('report', out)
  sweep = columns(out / 'sweep' / 'sweep.csv')
  for name in ('omega_v', 'mean_speed', 'ds_ratio', 'f_ratio', 'gait', 'cost_of_transport',
               'variation_of_energy', 'fell'):
    assert name in sweep
  with open(out / 'sweep' / 'sweep.csv') as f:
    assert [row['omega_v'] for row in csv.DictReader(f)] == ['0', '0.01']
  assert columns(out / 'energy' / 'energy_walk.csv') == [
      'time', 'kinetic', 'potential', 'elastic', 'total', 'x_dot', 'phase']
  assert columns(out / 'noise' / 'noise.csv') == [
      'gait', 'observation', 'sigma', 'trials', 'successes', 'rate']
  with open(out / 'noise' / 'noise.csv') as f:
    assert len(list(csv.DictReader(f))) == 16  # 8 observation groups x 2 gaits
  assert columns(out / 'steps' / 'steps_summary.csv') == ['gait', 'largest_step_mm']
  assert {'steps_to_converge', 'final_gait', 'final_speed'} <= set(
      columns(out / 'transition' / 'transition_summary.csv'))
  for png in ('sweep/sweep.png', 'sweep/energetics.png', 'energy/energy.png', 'noise/noise.png',
              'steps/steps.png', 'transition/transition.png',
              'transition/limit_cycles.png', 'transition/theta.png'):
    assert_png(out / png)
  summary = (out / 'summary.md').read_text()
  # The zero policy stands on its joint limits: no gait, no step crossed, no transition.
  assert '| speed range [m/s] | no gait | 0.51–3.02 |' in summary
  assert '| largest step, walking [cm] | none (fails on flat ground) | 1.0 |' in summary
  assert '| walk→run steps to converge | not settled | < 2 |' in summary
  assert '| x_dot | 0/1 | 0/1 |' in summary


def test_a_policy_file_runs_and_the_zero_policy_does_not_walk(tmp_path):
  path = str(tmp_path / 'p.safetensors')
  policy.save(path, Actor(14, 2, 100))
  rows = run('sweep', tmp_path / 'file', policy_path=path)
  assert len(rows) == 2
  zero = run('sweep', tmp_path / 'zero', omega_max=0.0, time_limit=3.0)
  assert zero[0]['gait'] == 'none' and abs(zero[0]['mean_speed']) < 0.05


def can_render():
  """Whether an offscreen OpenGL context works here (MUJOCO_GL=egl or osmesa)."""
  try:
    from biped_suite import suite  # pylint: disable=g-import-not-at-top
    env = suite.load('passive_biped', 'walk')
    env.reset()
    env.physics.render(8, 8, camera_id='passive_biped/side')
    return True
  except Exception:  # pylint: disable=broad-except  (no display, no EGL, no OSMesa)
    return False


@pytest.mark.skipif(not can_render(), reason='no offscreen OpenGL (set MUJOCO_GL=egl/osmesa)')
def test_video_renders_a_gif(tmp_path):
  run('video', tmp_path, policy_path='random', duration=0.3)
  with open(tmp_path / 'walk.gif', 'rb') as f:
    assert f.read(6) == b'GIF89a'


@pytest.mark.parametrize('overrides, message', [
    (dict(experiment='dance'), 'unknown experiment'),
    (dict(policy='missing.safetensors'), 'no policy file'),
    (dict(omega_min=1.0, omega_max=0.5), 'empty'),
    (dict(omega_step=0.0), 'omega_step'),
    (dict(workers=0), 'workers'),
])
def test_bad_input_fails_clearly_and_writes_nothing(tmp_path, overrides, message):
  out = tmp_path / 'out'
  config = rollout.defaults(**{**dict(experiment='sweep', policy='zero', out=str(out)), **TINY,
                               **overrides})
  with pytest.raises(ValueError, match=message):
    rollout.run(config)
  assert not out.exists()
  assert os.listdir(tmp_path) == []


def test_a_malformed_policy_file_fails_before_writing(tmp_path):
  bad = tmp_path / 'bad.safetensors'
  bad.write_bytes(b'garbage')
  (tmp_path / 'bad.json').write_text('{}')
  with pytest.raises(policy.PolicyFileError):
    run('sweep', tmp_path / 'out', policy_path=str(bad))
  assert not (tmp_path / 'out').exists()


def test_an_experiment_that_fails_midway_leaves_no_partial_output(tmp_path, monkeypatch):
  def broken(*args, **kwargs):
    raise RuntimeError('simulated crash')
  monkeypatch.setattr(csv_log, 'write', broken)
  with pytest.raises(RuntimeError, match='simulated'):
    run('energy', tmp_path / 'out')
  assert os.listdir(tmp_path) == []


def test_trials_start_from_the_initial_state_the_policy_was_trained_with(tmp_path):
  path = str(tmp_path / 'p.safetensors')
  policy.save(path, Actor(14, 2, 100), {'initial_speed': 0.5, 'seed': 3, 'hip_spring': 'leg_to_leg'})
  loaded = policy.load(path)
  assert trial_runner.environment_options(loaded) == {'initial_speed': 0.5,
                                                     'hip_spring': 'leg_to_leg'}
  assert trial_runner.environment_options(policy.load('zero')) == {}
  trial = trial_runner.Trial('command', {'omega_v': 0.0}, time_limit=0.02)
  _, trace = trial_runner.run_trial(trial, loaded)
  assert trace.x_dot[0] == pytest.approx(0.5)   # recorded at reset, before the first step


def test_ramps_are_found_in_the_recorded_command():
  omega_v = np.concatenate([np.zeros(5), np.linspace(0, 2.5, 6)[1:], np.full(4, 2.5),
                            np.linspace(2.5, 0, 4)[1:], np.zeros(3)])
  trace = types.SimpleNamespace(omega_v=omega_v)
  assert list(trial_runner.ramp_starts(trace)) == [4, 13]   # the last steps before each ramp
  assert list(trial_runner.ramp_starts(types.SimpleNamespace(omega_v=np.ones(10)))) == []


def test_transitions_of_a_policy_that_falls_before_its_ramps(tmp_path):
  rows = run('transition', tmp_path / 'random', 'random')   # falls within 1.5 s
  assert [r['profile'] for r in rows] == list(trial_runner.TRANSITIONS)
  assert all(r['fell'] and r['steps_to_converge'] == -1 for r in rows)
  assert_png(tmp_path / 'random' / 'transition.png')


@pytest.mark.parametrize('args, message', [
    (['--experiment=sweep', '--policy=missing.safetensors'], 'no policy file'),
    (['--experiment=sweep', '--policy=zero', '--workers=0'], '--workers must be >= 1'),
])
def test_the_binary_reports_a_mistake_in_one_line(tmp_path, args, message):
  result = subprocess.run([sys.executable, '-m', 'agents.rollout', *args, f'--out={tmp_path}/o'],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
  assert result.returncode == 2 and 'Traceback' not in result.stderr, result.stderr[-500:]
  lines = result.stderr.strip().splitlines()
  assert len(lines) == 1 and lines[0].startswith('agents.rollout: ') and message in lines[0]
  assert not os.path.exists(f'{tmp_path}/o')


def test_the_video_without_a_renderer_says_how_to_get_one(tmp_path):
  env = {k: v for k, v in os.environ.items() if k not in ('DISPLAY', 'WAYLAND_DISPLAY')}
  result = subprocess.run([sys.executable, '-m', 'agents.rollout', '--experiment=video',
                           '--policy=zero', '--duration=0.1', f'--out={tmp_path}/o'], cwd=ROOT,
                          capture_output=True, text=True, timeout=300,
                          env={**env, 'MUJOCO_GL': 'disable'})
  assert result.returncode == 2 and 'set MUJOCO_GL=egl' in result.stderr, result.stderr[-500:]


def test_an_experiment_without_mujoco_gl_runs_and_prints_no_renderer_warning(tmp_path):
  """Nothing of the report renders, so it needs no MUJOCO_GL (and, headless, no GLFW)."""
  env = {k: v for k, v in os.environ.items()
         if k not in ('MUJOCO_GL', 'PYOPENGL_PLATFORM', 'DISPLAY', 'WAYLAND_DISPLAY')}
  result = subprocess.run([sys.executable, '-m', 'agents.rollout', '--experiment=sweep',
                           '--policy=zero', '--omega_max=0.01', '--distance=1',
                           '--time_limit=1', '--workers=1', f'--out={tmp_path}/o'], cwd=ROOT,
                          capture_output=True, text=True, timeout=300, env=env)
  assert result.returncode == 0, result.stderr[-500:]
  assert 'GLFW' not in result.stderr and 'Warning' not in result.stderr, result.stderr[-500:]
  assert os.path.exists(f'{tmp_path}/o/sweep.csv')
