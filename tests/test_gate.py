"""The gate's judgement on synthetic trial rows: each criterion fails when, and only when, its
own rows break it; and the trials it asks for."""

import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from agents import policy
from agents.experiments import gate, trial_runner
from agents.learner.sac import Actor
from agents.records import checkpoint

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def passing_rows(start='default'):
  rows = [dict(check='walk', start=start, omega_v=0.0, fell=0, reached=1, distance=30.0,
               gait='walk', mean_speed=0.55),
          dict(check='run', start=start, omega_v=2.5, fell=0, reached=1, distance=30.0,
               gait='run', mean_speed=3.0)]
  for w in gate.SWEEP_COMMANDS:
    rows.append(dict(check='sweep', start=start, omega_v=w, fell=0, reached=1, distance=30.0,
                     gait='walk' if w < 0.3 else 'run' if w > 0.8 else 'transient',
                     mean_speed=0.5 + 1.2 * w))
  rows += [dict(check='transition', start=start, profile=p, fell=0, final_gait=g)
           for p, g in trial_runner.TRANSITIONS.items()]
  rows += [dict(check='steps', start=start, commanded=g, step_height_mm=mm, fell=0, reached=1)
           for g, top in gate.STEP_MAX_MM.items() for mm in range(top + 1)]
  return rows


def verdicts(rows):
  return {(c.name, c.start): c.passed for c in gate.judge(rows)}


def change(rows, match, **values):
  """`rows` with `values` set in the one row that has every item of `match`."""
  hits = [r for r in rows if all(r.get(k) == v for k, v in match.items())]
  assert len(hits) == 1, match
  hits[0].update(values)
  return rows


def test_synthetic_rows_of_a_good_policy_pass_every_check():
  checks = gate.judge(passing_rows())
  assert [c.name for c in checks] == ['walk', 'run', 'transition', 'sweep', 'steps walk',
                                      'steps run']
  assert all(c.passed for c in checks), gate.table(checks)
  assert 'strictly rising' in checks[3].detail


W0, W_LAST = gate.SWEEP_COMMANDS[0], gate.SWEEP_COMMANDS[-1]
MIDDLE = gate.SWEEP_COMMANDS[15]


@pytest.mark.parametrize('failing, match, values', [
    ('walk', dict(check='walk'), dict(fell=1)),
    ('walk', dict(check='walk'), dict(reached=0, distance=12.0)),
    ('walk', dict(check='walk'), dict(mean_speed=0.35)),
    ('walk', dict(check='walk'), dict(mean_speed=0.85)),
    ('walk', dict(check='walk'), dict(gait='transient')),
    ('run', dict(check='run'), dict(mean_speed=1.7)),
    ('run', dict(check='run'), dict(gait='walk')),
    ('run', dict(check='run'), dict(fell=1)),
    ('sweep', dict(check='sweep', omega_v=MIDDLE), dict(fell=1)),
    ('sweep', dict(check='sweep', omega_v=MIDDLE), dict(reached=0)),
    ('sweep', dict(check='sweep', omega_v=MIDDLE), dict(mean_speed=0.5 + 1.2 * MIDDLE - 0.3)),
    ('sweep', dict(check='sweep', omega_v=W0), dict(gait='transient')),
    ('sweep', dict(check='sweep', omega_v=W_LAST), dict(gait='transient')),
    ('transition', dict(check='transition', profile='walk_to_run'), dict(final_gait='walk')),
    ('transition', dict(check='transition', profile='run_to_walk'), dict(final_gait='transient')),
    ('transition', dict(check='transition', profile='walk_run_walk'), dict(fell=1)),
    ('steps walk', dict(check='steps', commanded='walk', step_height_mm=10), dict(fell=1)),
    ('steps walk', dict(check='steps', commanded='walk', step_height_mm=0), dict(reached=0)),
    ('steps run', dict(check='steps', commanded='run', step_height_mm=1), dict(fell=1)),
])
def test_each_criterion_fails_on_its_own_rows_only(failing, match, values):
  result = verdicts(change(passing_rows(), match, **values))
  assert result.pop((failing, 'default')) is False
  assert all(result.values()), result


def sweep_check(speeds):
  rows = passing_rows()
  for r, speed in zip([r for r in rows if r['check'] == 'sweep'], speeds):
    r['mean_speed'] = speed
  (sweep,) = [c for c in gate.judge(rows) if c.name == 'sweep']
  return sweep


def test_a_plateau_or_many_small_drops_in_the_sweep_fail():
  w = np.array(gate.SWEEP_COMMANDS)
  plateau = np.where(w < 0.3, 0.5 + 5 * w, 2.0)            # no faster beyond ω_v = 0.3
  assert not sweep_check(plateau).passed
  assert 'thirds' in sweep_check(plateau).detail
  sawtooth = 0.5 + 1.2 * w - 0.1 * np.arange(len(w))        # each step 0.1 m/s down at the end
  sawtooth[20:] = sawtooth[19] - 0.1 * np.arange(1, 11)
  failed = sweep_check(sawtooth)
  assert not failed.passed and 'slower than at a lower command' in failed.detail


def test_missing_rows_are_an_error_not_a_pass():
  rows = [r for r in passing_rows() if not (r['check'] == 'steps' and r['step_height_mm'] == 3)]
  with pytest.raises(ValueError, match='rows for the steps check'):
    gate.judge(rows)
  rows = [r for r in passing_rows() if r.get('profile') != 'run_to_walk']
  with pytest.raises(ValueError, match='rows for the transition check'):
    gate.judge(rows)


def test_a_small_dip_in_the_sweep_passes_and_is_reported():
  rows = change(passing_rows(), dict(check='sweep', omega_v=MIDDLE),
                mean_speed=0.5 + 1.2 * gate.SWEEP_COMMANDS[14] - 0.1)
  (sweep,) = [c for c in gate.judge(rows) if c.name == 'sweep']
  assert sweep.passed and '1 dips' in sweep.detail


def test_a_failure_from_one_start_fails_that_start_only():
  rows = passing_rows('default') + change(passing_rows('trained'),
                                          dict(check='run', start='trained'), fell=1)
  result = verdicts(rows)
  assert result.pop(('run', 'trained')) is False
  assert all(result.values()) and len(result) == 11


def test_a_trial_succeeds_only_by_covering_its_distance_without_a_fall():
  assert [trial_runner.success(dict(reached=r, fell=f)) for r, f in ((1, 0), (1, 1), (0, 0), (0, 1))
          ] == [1, 0, 0, 0]


def test_transition_trials_follow_the_suite_s_profiles():
  assert [trial_runner.ramps(p) for p in trial_runner.TRANSITIONS] == [1, 1, 2]
  assert [trial_runner.last_ramp_start(p) for p in trial_runner.TRANSITIONS] == [5.0, 5.0, 15.0]
  assert [trial_runner.transition_trial(p).time_limit
          for p in trial_runner.TRANSITIONS] == [15.0, 15.0, 25.0]
  assert trial_runner.transition_trial('walk_run_walk', {'ramp_start': 2.0}).time_limit == 22.0
  assert trial_runner.TRANSITIONS == {'walk_to_run': 'run', 'run_to_walk': 'walk',
                                'walk_run_walk': 'walk'}  # the gait of the final command


def test_the_gate_runs_from_the_default_start_and_the_policy_s_own(tmp_path):
  own = str(tmp_path / 'own.safetensors')
  policy.save(own, Actor(14, 2, 8), {'initial_speed': 0.5, 'hip_spring': 'leg_to_leg'})
  starts = gate.starts(policy.load(own))
  assert starts == {'default': {'initial_speed': 0.0, 'initial_leg_split': 0.2},
                    'trained': {'initial_speed': 0.5, 'initial_leg_split': 0.2}}
  assert list(gate.starts(policy.load('zero'))) == ['default']
  full = gate.trials(starts)
  assert len(full) == 2 * (2 + len(gate.SWEEP_COMMANDS) + 3 + 11 + 9)
  assert {t.task_kwargs['initial_speed'] for t in full if t.label['start'] == 'trained'} == {0.5}
  screen = gate.trials(starts, stages=('steady',))
  assert [(t.label['check'], t.label['start']) for t in screen] == [
      ('walk', 'default'), ('run', 'default'), ('walk', 'trained'), ('run', 'trained')]


def test_the_zero_policy_fails_the_first_stage_and_stops_there():
  checks, passed = gate.evaluate('zero', workers=2, stop_early=True)
  assert not passed
  assert [(c.name, c.passed) for c in checks] == [('walk', False), ('run', False)]
  assert checks[0].detail.startswith('fell') and 'class none' in checks[1].detail


@pytest.mark.parametrize('stage', ['transition', 'sweep', 'steps'])
def test_the_zero_policy_fails_every_stage_run_end_to_end(stage, monkeypatch):
  """Through the real trials, rows and judges: a policy that falls at once passes nothing.
  The sweep and the steps are cut to 6 commands and 0–2 mm, which the judges read alike."""
  monkeypatch.setattr(gate, 'SWEEP_COMMANDS', gate.SWEEP_COMMANDS[::5])
  monkeypatch.setattr(gate, 'STEP_MAX_MM', {'walk': 2, 'run': 2})
  checks, passed = gate.evaluate('zero', workers=2, stages=(stage,))
  assert not passed and checks and not any(c.passed for c in checks), gate.table(checks)


def evaluate_binary(*args):
  return subprocess.run([sys.executable, '-m', 'agents.evaluate', *args], cwd=ROOT,
                        capture_output=True, text=True, timeout=300)


def assert_one_line_error(result, message):
  """A user's mistake: exit status 2 and one line on stderr that names it, no traceback."""
  assert result.returncode == 2, result.stderr[-500:]
  assert message in result.stderr and len(result.stderr.strip().splitlines()) == 1, result.stderr


def test_the_binary_exits_1_on_a_failing_policy_and_2_on_bad_input():
  failing = evaluate_binary('--policy=zero', '--stages=steady')
  assert failing.returncode == 1
  assert '| walk | default | FAIL | fell' in failing.stdout and 'FAIL: 0 of 2' in failing.stdout
  for args, message in ((['--stages=steady'], 'one of --policy and --checkpoint'),
                        (['--policy=zero', '--stages=dance'], '--stages must name'),
                        (['--policy=missing.safetensors'], 'no policy file')):
    assert_one_line_error(evaluate_binary(*args), message)


SEED_0_BEST = os.path.join(ROOT, 'results', 'seeds_lp3_at_600k', 'seed_0', 'best.safetensors')


def write_checkpoint(path, learner, average=None, config=None):
  """A training checkpoint's parts that the gate reads: step, config and the actors' weights."""
  agent = {'actor': learner.state_dict()}
  if average is not None:
    agent['actor_average'] = average.state_dict()
  checkpoint.save(str(path), {'step': 1234, 'config': config or {'hidden': 8}, 'agent': agent})
  return str(path)


def zero_actor(hidden):
  actor = Actor(14, 2, hidden)
  torch.nn.init.zeros_(actor.head.weight)  # tanh(0): a = 0 from every state
  torch.nn.init.zeros_(actor.head.bias)
  return actor


def test_a_checkpoint_s_evaluated_actor_is_its_average_and_else_its_learner(tmp_path):
  learner, average = Actor(14, 2, 8), Actor(14, 2, 8)
  both = write_checkpoint(tmp_path / 'both.pt', learner, average)
  plain = write_checkpoint(tmp_path / 'plain.pt', learner)
  for path, which, expected in ((both, 'evaluated', average), (both, 'learner', learner),
                                (plain, 'evaluated', learner), (plain, 'learner', learner)):
    actor, config, step = policy.checkpoint_actor(path, which)
    assert (config, step) == ({'hidden': 8}, 1234)
    for name, value in expected.state_dict().items():
      assert torch.equal(actor.state_dict()[name], value), (path, which, name)
  with pytest.raises(ValueError, match='must be one of'):
    policy.checkpoint_actor(both, 'target')
  checkpoint.save(str(tmp_path / 'other.pt'), {'step': 1, 'weights': {}})
  with pytest.raises(checkpoint.CheckpointError, match="does not hold a training run's actor"):
    policy.checkpoint_actor(str(tmp_path / 'other.pt'), 'evaluated')
  wrong_size = write_checkpoint(tmp_path / 'wide.pt', Actor(14, 2, 16))
  with pytest.raises(checkpoint.CheckpointError, match="does not hold a training run's actor"):
    policy.checkpoint_actor(wrong_size, 'learner')


def test_the_binary_gates_the_actor_of_a_checkpoint_that_it_is_asked_for(tmp_path):
  """The average is a walking policy (seed 0's) and the learner a = 0: only the first passes."""
  walker = policy.load(SEED_0_BEST)
  path = write_checkpoint(tmp_path / 'checkpoint.pt', zero_actor(walker.meta['hidden']),
                          walker.actor, walker.meta['config'])
  evaluated = evaluate_binary(f'--checkpoint={path}', '--stages=steady')
  assert evaluated.returncode == 0, evaluated.stdout + evaluated.stderr[-500:]
  assert 'the evaluated actor at step 1234' in evaluated.stdout
  assert '| run | default | pass |' in evaluated.stdout
  learner = evaluate_binary(f'--checkpoint={path}', '--actor=learner', '--stages=steady')
  assert learner.returncode == 1 and '| walk | default | FAIL | fell' in learner.stdout
  for args, message in (([f'--checkpoint={path}', '--policy=zero'], 'one of --policy and'),
                        (['--policy=zero', '--actor=learner'], '--actor picks an actor'),
                        ([f'--checkpoint={tmp_path}/missing.pt'], 'no checkpoint at')):
    assert_one_line_error(evaluate_binary(*args, '--stages=steady'), message)
