"""The training binary, checkpoints and policy files."""

import csv
import dataclasses
import json
import logging
import os
import re
import signal
import subprocess
import sys
import time
from unittest import mock

import numpy as np
import pytest
import safetensors.torch
import torch
from absl import flags

import biped_suite
from agents import policy
from agents.experiments import gate
from agents.learner import sac
from agents.learner.actor_worker import Updates
from agents.learner.reference import f_sym, sample
from agents.learner.replay import Replay
from agents.learner.sac import SAC, Actor, Config
from agents.records import checkpoint, machine
from agents.training import loop, options
from agents.training.collector import ActorCopy, Collector, CollectorProcess, unpack
from biped_suite import curriculum, rewards

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# The paper's options at a small scale, the actor's half of the update inline: the second
# process gives the same numbers (test_second_processes_give_the_inline_run_exactly,
# test_the_loop_is_plain_sac) and would add its start, about 3 s, to every run here.
FAST = dict(options.PAPER, learning_starts=100, checkpoint_every=150, eval_every=10**9,
            replay_size=5000, progress_every=0.5, gate=False, actor_gradients='inline')


def paper_options(**overrides):
  return options.RunOptions(**{**options.PAPER, **overrides})


def run_in_process(workdir, **overrides):
  return loop.train(options.RunOptions(workdir=str(workdir), **{**FAST, **overrides}))


@pytest.mark.parametrize('overrides', [
    dict(symmetry='reward', curriculum='scaled'),   # crosses LP1 -> LP2 -> LP3 in 300 steps
    dict(symmetry='loss', curriculum='scaled'),
    dict(symmetry='off', autotune=True),
    dict(normalise=False, fixed_omega_v_range=['1.5', '2.5']),
    dict(without_lp1=True, curriculum='scaled', hip_spring='leg_to_leg'),
    dict(without_lp2=True, curriculum='scaled', forward_threshold=0.2, initial_speed=0.5,
         fall_penalty=20.0),
    dict(step_height_range=['0', '0.01'], k_hip=12.5, c_hip=0.5, initial_speed_range=[0, 0.5]),
], ids=lambda d: ','.join(f'{k}={v}' for k, v in d.items()))
def test_the_binary_runs_with_each_flag_combination(tmp_path, overrides):
  run_in_process(tmp_path, total_steps=300, **overrides)
  with open(tmp_path / 'log.csv') as f:
    header, *rows = f.read().splitlines()
  assert header.split(',') == list(loop.LOG_FIELDS)
  assert rows and checkpoint.load(str(tmp_path / 'checkpoint.pt'))['step'] == 300
  phases = {row.split(',')[1] for row in rows}
  if overrides.get('curriculum') == 'scaled' and not overrides.get('without_lp1'):
    assert 'LP1' in phases
  assert (tmp_path / 'checkpoint.pt').exists() and (tmp_path / 'replay.pt').exists()
  assert policy.load(str(tmp_path / 'policy.safetensors'))(np.zeros(14)).shape == (2,)
  config = json.loads((tmp_path / 'config.json').read_text())
  assert config['total_steps'] == 300


def test_evaluation_rows_cover_the_three_commands(tmp_path):
  run_in_process(tmp_path, total_steps=200, eval_every=100)
  with open(tmp_path / 'eval.csv') as f:
    rows = f.read().splitlines()[1:]
  assert [float(r.split(',')[2]) for r in rows[:3]] == [0.0, 1.0, 2.5]


def evaluations(workdir):
  """eval.csv's rows, one per evaluation (its first command's)."""
  with open(workdir / 'eval.csv') as f:
    rows = list(csv.DictReader(f))
  assert [float(r['omega_v']) for r in rows] == list(loop.EVAL_COMMANDS) * (len(rows) // 3)
  return rows[::3]


def test_the_gate_runs_at_evaluations_and_an_untrained_actor_fails_it(tmp_path):
  run_in_process(tmp_path, total_steps=300, eval_every=100, gate=True)
  rows = evaluations(tmp_path)
  assert len(rows) >= 2
  assert all(r['gate'].startswith('fail: walk (') for r in rows), rows[0]['gate']
  assert all(r['time_to_gate_steps'] == '' for r in rows)
  assert not (tmp_path / loop.BEST).exists()
  assert not [name for name in os.listdir(tmp_path) if name.startswith('.gate-')]


def test_the_first_actor_to_pass_the_gate_is_kept_with_its_time_to_gate(tmp_path, monkeypatch,
                                                                         caplog):
  calls = []

  def fake_gate(actor, config, workers, stop_early, folder):  # fails once, then passes
    calls.append(len(calls))
    check = gate.Check('walk', 'default', len(calls) >= 2, 'synthetic')
    return [check], check.passed
  monkeypatch.setattr(gate, 'evaluate_actor', fake_gate)
  with caplog.at_level(logging.INFO):
    run_in_process(tmp_path, total_steps=500, eval_every=50, gate=True)
  assert calls == [0, 1]  # not run again once passed
  first, second, *later = evaluations(tmp_path)
  fails = [r.getMessage() for r in caplog.records if 'the gate fails' in r.getMessage()]
  assert fails == [f"step {first['step']}: the gate fails walk (default): synthetic"]
  assert later, 'the run should evaluate after the pass too'
  assert (first['gate'], first['time_to_gate_steps']) == ('fail: walk (default)', '')
  assert (second['gate'], second['time_to_gate_steps']) == ('pass', second['step'])
  assert all((r['gate'], r['time_to_gate_steps']) == ('', second['step']) for r in later)
  best = policy.load(str(tmp_path / loop.BEST))
  assert best.meta['time_to_gate']['steps'] == int(second['step'])
  assert best.meta['time_to_gate']['wall_s'] == int(second['time_to_gate_s'])
  assert '| walk | default | pass | synthetic |' in best.meta['gate']
  assert best.meta['config']['total_steps'] == 500
  state = checkpoint.load(str(tmp_path / 'checkpoint.pt'))
  assert state['time_to_gate']['steps'] == int(second['step'])


def test_the_best_policys_sidecar_names_every_cpu_that_trained_it(tmp_path, monkeypatch):
  passes = []
  monkeypatch.setattr(gate, 'evaluate_actor', lambda *args, **kwargs: (
      [gate.Check('walk', 'default', bool(passes), 'synthetic')], bool(passes)))
  run_in_process(tmp_path, total_steps=150, eval_every=50, gate=True)
  here = machine.cpu()
  assert checkpoint.load(str(tmp_path / 'checkpoint.pt'))['cpus'] == [here]
  passes.append(True)  # resumed on another machine, where the gate then passes
  monkeypatch.setattr(machine, 'cpu', lambda: 'Other CPU, torch kernels AVX512')
  run_in_process(tmp_path, total_steps=300, eval_every=50, gate=True, resume=True)
  cpus = [here, 'Other CPU, torch kernels AVX512']
  assert policy.load(str(tmp_path / loop.BEST)).meta['cpus'] == cpus
  assert checkpoint.load(str(tmp_path / 'checkpoint.pt'))['cpus'] == cpus


def test_stop_at_gate_ends_the_run_at_the_first_pass_with_a_checkpoint(tmp_path, monkeypatch):
  def fake_gate(actor, config, workers, stop_early, folder):  # fails once, then passes
    check = gate.Check('walk', 'default', fake_gate.calls > 0, 'synthetic')
    fake_gate.calls += 1
    return [check], check.passed
  fake_gate.calls = 0
  monkeypatch.setattr(gate, 'evaluate_actor', fake_gate)
  run_in_process(tmp_path, total_steps=5000, eval_every=50, gate=True, stop_at_gate=True)
  first, second = evaluations(tmp_path)  # nothing after the pass
  assert (first['gate'], second['gate']) == ('fail: walk (default)', 'pass')
  state = checkpoint.load(str(tmp_path / 'checkpoint.pt'))
  assert state['step'] == int(second['step']) < 5000
  assert state['time_to_gate']['steps'] == state['step']
  # Resumed, the run is over: nothing more is trained or evaluated.
  run_in_process(tmp_path, total_steps=5000, eval_every=50, gate=True, stop_at_gate=True,
                 resume=True)
  assert checkpoint.load(str(tmp_path / 'checkpoint.pt'))['step'] == state['step']
  assert len(evaluations(tmp_path)) == 2


def test_n_step_and_updates_per_step_are_recorded_and_checked(tmp_path):
  run_in_process(tmp_path, total_steps=300, n_step=3, updates_per_step=2)
  config = json.loads((tmp_path / 'config.json').read_text())
  assert (config['n_step'], config['updates_per_step']) == (3, 2)
  for name in ('n_step', 'updates_per_step'):
    for bad in (0, 2.5):
      with pytest.raises(ValueError, match=f'{name} must be an integer >= 1'):
        options.RunOptions(**{name: bad})


def test_resume_refuses_changed_flags_and_stale_workdirs(tmp_path):
  run_in_process(tmp_path, total_steps=200)
  with pytest.raises(ValueError, match='seed'):
    run_in_process(tmp_path, total_steps=300, resume=True, seed=5)
  with pytest.raises(ValueError, match='--resume'):
    run_in_process(tmp_path, total_steps=300)          # would overwrite the earlier run's logs
  assert checkpoint.load(str(tmp_path / 'checkpoint.pt'))['step'] == 200
  # The process layout is speed-only: it may change on --resume.
  run_in_process(tmp_path, total_steps=300, resume=True, collector='process',
                 actor_gradients='inline')
  assert checkpoint.load(str(tmp_path / 'checkpoint.pt'))['step'] == 300


def test_resume_refills_a_missing_or_mismatched_replay(tmp_path, caplog):
  run_in_process(tmp_path, total_steps=200)
  os.remove(tmp_path / 'replay.pt')
  run_in_process(tmp_path, total_steps=300, resume=True)
  assert 'no ' in caplog.text and 'refilled replay' in caplog.text
  replay = checkpoint.load(str(tmp_path / 'replay.pt'))
  assert replay['step'] == 300 and replay['size'] == 100   # refilled from step 200 on
  caplog.clear()
  checkpoint.save(str(tmp_path / 'replay.pt'), {**replay, 'step': 123})
  run_in_process(tmp_path, total_steps=400, resume=True)
  assert 'from step 123' in caplog.text


def binary(workdir, total_steps):
  # Checkpoints land before and after learning starts (step 300), so a kill can hit either.
  args = [sys.executable, '-m', 'agents.train', f'--workdir={workdir}',
          f'--total_steps={total_steps}', '--learning_starts=300', '--checkpoint_every=100',
          '--eval_every=1000000', '--replay_size=5000', '--resume', '--nogate']
  return args


def test_an_averaged_actor_is_evaluated_saved_and_read_back_and_learning_is_unchanged(tmp_path):
  plain, averaged = tmp_path / 'plain', tmp_path / 'averaged'
  run_in_process(plain, total_steps=300)
  agent = run_in_process(averaged, total_steps=300, eval_every=150, actor_average_rate=0.01)
  rows = lambda d: [','.join(l.split(',')[:8]) for l in (d / 'log.csv').read_text().splitlines()]
  assert rows(plain) == rows(averaged)  # the same learning and acting
  state = checkpoint.load(str(averaged / 'checkpoint.pt'))['agent']
  saved = safetensors.torch.load_file(str(averaged / 'policy.safetensors'))
  assert set(saved) == set(state['actor_average'])
  for name, value in state['actor_average'].items():
    assert torch.equal(saved[name], value)
  assert not all(torch.equal(state['actor'][n], v) for n, v in state['actor_average'].items())
  assert agent.evaluated_actor is agent.actor_average
  for which, expected in (('evaluated', agent.actor_average), ('learner', agent.actor)):
    read, _, step = policy.checkpoint_actor(str(averaged / 'checkpoint.pt'), which)
    assert step == 300  # the gate's command reads the trainer's names for both actors
    for name, value in expected.state_dict().items():
      assert torch.equal(read.state_dict()[name], value), (which, name)


def test_kill_then_resume_reproduces_the_uninterrupted_run(tmp_path):
  straight, killed = tmp_path / 'straight', tmp_path / 'killed'
  subprocess.run(binary(straight, 600), cwd=ROOT, check=True, capture_output=True)
  process = subprocess.Popen(binary(killed, 600), cwd=ROOT, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
  deadline = time.time() + 120
  while not (killed / 'checkpoint.pt').exists() and time.time() < deadline:
    time.sleep(0.05)
  process.send_signal(signal.SIGKILL)
  process.wait()
  interrupted_at = checkpoint.load(str(killed / 'checkpoint.pt'))['step']
  assert interrupted_at < 600
  subprocess.run(binary(killed, 600), cwd=ROOT, check=True, capture_output=True)
  a = checkpoint.load(str(straight / 'checkpoint.pt'))
  b = checkpoint.load(str(killed / 'checkpoint.pt'))
  assert a['step'] == b['step'] == 600
  for part in ('actor', 'critic', 'critic_target', 'optimizer'):
    for name, value in a['agent'][part].items():
      torch.testing.assert_close(b['agent'][part][name], value, rtol=0, atol=0)
  torch.testing.assert_close(a['torch_rng'], b['torch_rng'], rtol=0, atol=0)
  replay_a = checkpoint.load(str(straight / 'replay.pt'))
  replay_b = checkpoint.load(str(killed / 'replay.pt'))
  torch.testing.assert_close(replay_a['reward'], replay_b['reward'], rtol=0, atol=0)
  rows = lambda d: (d / 'log.csv').read_text().splitlines()
  strip = lambda lines: [','.join(l.split(',')[:8]) for l in lines]  # drop timings and losses
  assert strip(rows(straight)) == strip(rows(killed))


def test_truncated_or_corrupt_checkpoints_raise_a_clear_error(tmp_path):
  path = tmp_path / 'checkpoint.pt'
  checkpoint.save(str(path), {'step': 3, 'weights': torch.ones(1000)})
  assert checkpoint.load(str(path))['step'] == 3
  data = path.read_bytes()
  path.write_bytes(data[:len(data) // 2])
  with pytest.raises(checkpoint.CheckpointError, match='truncated or corrupt'):
    checkpoint.load(str(path))
  path.write_bytes(b'not a checkpoint')
  with pytest.raises(checkpoint.CheckpointError):
    checkpoint.load(str(path))
  with pytest.raises(checkpoint.CheckpointError, match='no checkpoint'):
    checkpoint.load(str(tmp_path / 'missing.pt'))


def test_policy_files_round_trip_and_reject_bad_files(tmp_path):
  torch.manual_seed(0)
  actor = Actor(14, 2, 100)
  path = str(tmp_path / 'p.safetensors')
  policy.save(path, actor, {'note': 'test'})
  loaded = policy.load(path)
  state = np.random.RandomState(0).normal(size=(5, 14))
  with torch.no_grad():
    expected = actor(torch.as_tensor(state, dtype=torch.float32)).numpy()
  np.testing.assert_allclose(loaded(state), expected, rtol=1e-6)
  assert loaded(state[0]).shape == (2,)
  meta = json.loads((tmp_path / 'p.json').read_text())
  assert meta['observation'] == list(biped_suite.STATE_NAMES)
  assert meta['action_scale_newton'] == 600.0 and meta['config'] == {'note': 'test'}

  with pytest.raises(policy.PolicyFileError, match='no policy file'):
    policy.load(str(tmp_path / 'missing.safetensors'))
  (tmp_path / 'p.json').write_text('{not json')
  with pytest.raises(policy.PolicyFileError, match='sidecar'):
    policy.load(path)
  (tmp_path / 'p.json').write_text(json.dumps({**meta, 'observation': ['x']}))
  with pytest.raises(policy.PolicyFileError, match='not a'):
    policy.load(path)
  (tmp_path / 'p.json').write_text(json.dumps(meta))
  safetensors.torch.save_file({'trunk.0.weight': torch.zeros(3, 3)}, path)
  with pytest.raises(policy.PolicyFileError, match='not a readable policy'):
    policy.load(path)


def test_builtin_policies():
  assert np.all(policy.load('zero')(np.ones((3, 14))) == 0)
  a = policy.load('random', seed=1)(np.ones((4, 14)))
  assert a.shape == (4, 2) and np.all(np.abs(a) <= 1) and np.std(a) > 0
  np.testing.assert_array_equal(policy.load('random', seed=1)(np.ones((4, 14))), a)


def test_learning_curve_plots_a_run_and_rejects_other_folders(tmp_path):
  from agents import learning_curve  # pylint: disable=g-import-not-at-top
  run_in_process(tmp_path / 'run', total_steps=200, eval_every=100)
  out = learning_curve.plot(str(tmp_path / 'run'), str(tmp_path / 'curve.png'), window=2)
  with open(out, 'rb') as f:
    assert f.read(8) == b'\x89PNG\r\n\x1a\n'
  with pytest.raises(FileNotFoundError, match='training work folder'):
    learning_curve.plot(str(tmp_path), str(tmp_path / 'x.png'), window=2)


def test_learning_curve_bands_count_falls_by_command_and_window():
  from agents import learning_curve  # pylint: disable=g-import-not-at-top
  episodes = [dict(step=s, omega_v=w, fell=f, episode_length=n, mean_abs_x_dot=v)
              for s, w, f, n, v in [(10, 0.0, 1, 200, 0.2), (90, 0.05, 0, 1000, 0.6),
                                    (95, 2.2, 1, 100, 1.0), (150, 0.0, 0, 1000, 0.5)]]
  rows = learning_curve.bands(episodes, window=100, edges=[0, 0.1, 2.5])
  assert rows == [(0, [(0.5, 600.0, 0.4), (1.0, 100.0, 1.0)]),
                  (100, [(0.0, 1000.0, 0.5), None])]
  table = learning_curve.bands_table(rows, [0, 0.1, 2.5], window=100).splitlines()
  assert table[0] == '| steps [k] | 0–0.1 | 0.1–2.5 |' and table[1] == '|---|---|---|'
  assert table[2:] == ['| 0–0.1 | 0.50, 600, 0.4 | 1.00, 100, 1.0 |',
                       '| 0.1–0.2 | 0.00, 1000, 0.5 | – |']
  assert learning_curve.bands([], window=100, edges=[0, 1]) == []  # plot then names the folder
  for window, edges in ((0, [0, 1]), (100, [1]), (100, [1, 1])):
    with pytest.raises(ValueError, match='increasing edges'):
      learning_curve.bands(episodes, window, edges)


@pytest.mark.parametrize('collector, actor_gradients', [('process', 'inline'),
                                                        ('inline', 'process')])
def test_second_processes_give_the_inline_run_exactly(tmp_path, collector, actor_gradients):
  inline, split = tmp_path / 'inline', tmp_path / 'split'
  run_in_process(inline, total_steps=400, collector='inline', actor_gradients='inline',
                 symmetry='reward', curriculum='scaled')
  run_in_process(split, total_steps=400, collector=collector, actor_gradients=actor_gradients,
                 symmetry='reward', curriculum='scaled')
  a = checkpoint.load(str(inline / 'checkpoint.pt'))
  b = checkpoint.load(str(split / 'checkpoint.pt'))
  for part in ('actor', 'critic', 'optimizer'):
    for name, value in a['agent'][part].items():
      torch.testing.assert_close(b['agent'][part][name], value, rtol=0, atol=0)
  torch.testing.assert_close(a['noise_rng'], b['noise_rng'], rtol=0, atol=0)
  replay_a = checkpoint.load(str(inline / 'replay.pt'))
  replay_b = checkpoint.load(str(split / 'replay.pt'))
  for name in ('obs', 'action', 'reward'):
    torch.testing.assert_close(replay_a[name], replay_b[name], rtol=0, atol=0)


def test_a_failing_collector_process_raises_its_error_here():
  with pytest.raises(RuntimeError, match='unknown task_kwargs'):
    CollectorProcess({'bogus': 1.0}, seed=0, hidden=8, symmetry_reward=False)
  collector = CollectorProcess({}, seed=0, hidden=8, symmetry_reward=False)
  try:
    with pytest.raises(RuntimeError, match='before reset'):
      collector.request(True, torch.zeros(collector.actor_size))
      collector.result()
  finally:
    collector.close()


def test_init_from_starts_a_run_from_trained_networks(tmp_path):
  run_in_process(tmp_path / 'first', total_steps=300)
  first = str(tmp_path / 'first' / 'checkpoint.pt')
  first_replay = checkpoint.load(str(tmp_path / 'first' / 'replay.pt'))
  # With the replay beside the checkpoint: it is this run's replay, and learning starts at once.
  run_in_process(tmp_path / 'second', total_steps=200, learning_starts=500, init_from=first)
  replay = checkpoint.load(str(tmp_path / 'second' / 'replay.pt'))
  assert replay['size'] == first_replay['size'] + 200
  torch.testing.assert_close(replay['obs'][:300], first_replay['obs'], rtol=0, atol=0)
  a = checkpoint.load(first)['agent']['actor']
  b = checkpoint.load(str(tmp_path / 'second' / 'checkpoint.pt'))['agent']['actor']
  assert any(not torch.equal(a[name], b[name]) for name in a)
  config = json.loads((tmp_path / 'second' / 'config.json').read_text())
  assert config['init_from'] == first
  # Without it, the policy fills a new replay and no update runs before --learning_starts.
  os.remove(tmp_path / 'first' / 'replay.pt')
  run_in_process(tmp_path / 'third', total_steps=200, learning_starts=500, init_from=first)
  b = checkpoint.load(str(tmp_path / 'third' / 'checkpoint.pt'))['agent']['actor']
  for name, value in a.items():
    torch.testing.assert_close(b[name], value, rtol=0, atol=0)
  # The replay's first action is the actor's sample under the collector's noise stream.
  replay = checkpoint.load(str(tmp_path / 'third' / 'replay.pt'))
  assert replay['size'] == 200
  actor = Actor(14, 2, 100)
  actor.load_state_dict(a)
  with torch.no_grad():
    expected = sample(actor, replay['obs'][:1], generator=torch.Generator().manual_seed(0))
  torch.testing.assert_close(replay['action'][:1], expected)


def test_init_from_rejects_a_bad_or_mismatched_checkpoint(tmp_path):
  run_in_process(tmp_path / 'small', total_steps=150, hidden=16)
  with pytest.raises(ValueError, match='does not hold an agent of this size'):
    run_in_process(tmp_path / 'big', total_steps=150,
                   init_from=str(tmp_path / 'small' / 'checkpoint.pt'))
  (tmp_path / 'junk.pt').write_bytes(b'not a checkpoint')
  with pytest.raises(checkpoint.CheckpointError):
    run_in_process(tmp_path / 'other', total_steps=150, init_from=str(tmp_path / 'junk.pt'))


def test_omega_v_range_sets_every_phase(tmp_path):
  run_in_process(tmp_path, total_steps=300, omega_v_range=['0.5', '0.5'], curriculum='scaled')
  with open(tmp_path / 'log.csv') as f:
    rows = list(csv.DictReader(f))
  assert rows and {float(r['omega_v']) for r in rows} == {0.5}
  phases = json.loads((tmp_path / 'config.json').read_text())['phases']
  assert [p['omega_v_range'] for p in phases] == [[0.5, 0.5]] * 3
  with pytest.raises(ValueError, match='not both'):
    run_in_process(tmp_path / 'x', total_steps=100, omega_v_range=['0', '1'],
                   fixed_omega_v_range=['0', '1'])
  with pytest.raises(ValueError, match='not both'):
    run_in_process(tmp_path / 'z', total_steps=100, omega_v_range=['0', '1'],
                   lp3_omega_v_range=['0', '2.93'])
  with pytest.raises(ValueError, match='two numbers'):
    run_in_process(tmp_path / 'y', total_steps=100, omega_v_range=['1'])
  for bad in (['1'], ['2', '1']):
    with pytest.raises(ValueError, match='lp3_omega_v_range is two numbers'):
      run_in_process(tmp_path / 'w', total_steps=100, lp3_omega_v_range=bad)
  with pytest.raises(ValueError, match='0 <= low'):
    run_in_process(tmp_path / 'v', total_steps=100, lp3_omega_v_range=['-1', '2'])
  assert not (tmp_path / 'x').exists() and not (tmp_path / 'w').exists()


def test_command_switches_start_in_the_phase_named(tmp_path):
  run_in_process(tmp_path, total_steps=300, command_switch_probability=0.5,
                 command_switch_from='LP2', curriculum='scaled')
  phases = json.loads((tmp_path / 'config.json').read_text())['phases']
  assert [p['command_switch_probability'] for p in phases] == [0.0, 0.5, 0.5]
  args = paper_options(command_switch_probability=0.25, without_lp1=True)
  assert [p.command_switch_probability for p in loop.build_curriculum(args).phases] == [0.25] * 2
  assert all(p.command_switch_probability == 0 for p in loop.build_curriculum(
      paper_options(command_switch_from='LP3')).phases)  # no share: no switches anywhere
  with pytest.raises(ValueError, match='command_switch_from must be one of'):
    paper_options(command_switch_probability=0.5, command_switch_from='LP4')
  with pytest.raises(ValueError, match=r'in \[0, 1\]'):
    run_in_process(tmp_path / 'x', total_steps=100, command_switch_probability=1.5)
  assert not (tmp_path / 'x').exists()


def test_lp3_low_command_probability_sets_lp3_alone(tmp_path):
  run_in_process(tmp_path, total_steps=300, low_command_probability=0.5,
                 lp3_low_command_probability=0.2, curriculum='scaled')
  config = json.loads((tmp_path / 'config.json').read_text())
  assert config['lp3_low_command_probability'] == 0.2
  assert [p['low_command_probability'] for p in config['phases']] == [0.5, 0.5, 0.2]
  args = paper_options(lp3_low_command_probability=0.0)  # given at 0, it is still LP3's
  assert [p.low_command_probability for p in loop.build_curriculum(args).phases] == [0, 0, 0]
  args = paper_options(low_command_probability=0.4, without_lp2=True)
  assert [p.low_command_probability for p in loop.build_curriculum(args).phases] == [0.4] * 2
  for bad in (-0.1, 1.5):
    with pytest.raises(ValueError, match=r'low command probability must be in \[0, 1\]'):
      run_in_process(tmp_path / 'x', total_steps=100, lp3_low_command_probability=bad)
  assert not (tmp_path / 'x').exists()


def test_phase_ends_set_where_lp3_starts(tmp_path, caplog):
  caplog.set_level(logging.INFO)
  run_in_process(tmp_path, total_steps=300, phase_ends=['20', '100'], curriculum='scaled')
  config = json.loads((tmp_path / 'config.json').read_text())
  assert [p['end_step'] for p in config['phases']] == [20, 100, 300]
  # The phase of each episode is the one at its first step (LP2 is skipped if no episode starts
  # in it).
  def phase(step):
    return 'LP1' if step < 20 else 'LP2' if step < 100 else 'LP3'
  changes = [re.fullmatch(r'step (\d+): (LP\d) -> (LP\d)', m) for m in caplog.messages]
  changes = [(int(m[1]), m[2], m[3]) for m in changes if m]
  assert changes and changes[-1][2] == 'LP3'
  for (step, old, new), before in zip(changes, [0] + [c[0] for c in changes]):
    assert (old, new) == (phase(before), phase(step))
  # With the ends given, --total_steps sets only where the run stops: a longer run is the
  # same run up to there.
  run_in_process(tmp_path / 'longer', total_steps=450, phase_ends=['20', '100'],
                 curriculum='scaled')
  def learning(workdir):  # log.csv's rows of episodes ended before step 300, less the clock
    with open(workdir / 'log.csv') as f:
      return [{k: v for k, v in r.items() if k not in ('wall_s', 'updates_per_s')}
              for r in csv.DictReader(f) if int(r['step']) < 300]
  rows = learning(tmp_path)
  assert rows[-1]['phase'] == 'LP3' and rows[-1]['critic_loss']  # it learnt in LP3
  assert learning(tmp_path / 'longer') == rows
  for schedule in ('paper', 'scaled'):  # the ends replace either schedule
    args = paper_options(total_steps=3_000_000, curriculum=schedule,
                              phase_ends=(150_000, 600_000))
    assert [p.end_step for p in loop.build_curriculum(args).phases] == [
        150_000, 600_000, 3_000_000]
  for bad, message in ((['100', '400'], 'increasing'), (['50.5', '100'], 'whole steps'),
                       (['200', '100'], 'phase_ends is two numbers')):
    with pytest.raises(ValueError, match=message):
      run_in_process(tmp_path / 'x', total_steps=300, phase_ends=bad)
  assert not (tmp_path / 'x').exists()


def test_lp3_initial_speed_range_sets_lp3_alone(tmp_path):
  args = paper_options(initial_speed_range=(0.0, 0.5), lp3_initial_speed_range=(0.0, 2.5))
  assert [p.initial_speed_range for p in loop.build_curriculum(args).phases] == [
      None, None, (0.0, 2.5)]
  assert loop.task_kwargs(args)['initial_speed_range'] == (0.0, 0.5)  # LP1 and LP2's start
  with pytest.raises(ValueError, match='finite'):
    run_in_process(tmp_path / 'x', total_steps=300, lp3_initial_speed_range=['0', 'inf'])
  assert not (tmp_path / 'x').exists()


def test_lp3_omega_v_range_sets_lp3_alone(tmp_path):
  run_in_process(tmp_path, total_steps=300, lp3_omega_v_range=['0', '2.93'],
                 fixed_omega_v_range=['0.5', '1'], curriculum='scaled')
  config = json.loads((tmp_path / 'config.json').read_text())
  assert config['lp3_omega_v_range'] == [0.0, 2.93]
  assert [p['omega_v_range'] for p in config['phases']] == [[0.5, 1.0], [0.5, 1.0], [0.0, 2.93]]


@pytest.mark.parametrize('actor_gradients, symmetry, updates_per_step, n_step, layer_norm', [
    ('inline', 'reward', 1, 1, False), ('process', 'reward', 1, 1, False),
    ('process', 'loss', 1, 1, False), ('process', 'loss', 2, 3, False),
    ('inline', 'loss', 1, 1, True)])  # the worker with layer norm: test_actor_worker.py
def test_the_loop_is_plain_sac(tmp_path, actor_gradients, symmetry, updates_per_step, n_step,
                               layer_norm):
  """The overlapped loop (the next step during the update, the next batch drawn while the
  worker finishes) gives what the plain loop written here gives: step, add, sample, update
  (`updates_per_step` times), with the action of step t + 1 from the actor before the step's
  last update, and ω_s of the mirror loss set at the episode end where a phase begins."""
  total, starts = 400, FAST['learning_starts']
  run = dict(total_steps=total, symmetry=symmetry, curriculum='scaled',
             updates_per_step=updates_per_step, n_step=n_step, critic_layer_norm=layer_norm)
  trained = run_in_process(tmp_path, actor_gradients=actor_gradients, **run)

  args = options.RunOptions(**{**FAST, **run})
  torch.manual_seed(0)
  agent = SAC(biped_suite.OBSERVATION_SIZE, biped_suite.ACTION_SIZE,
              Config(critic_layer_norm=layer_norm),
              mirror=(biped_suite.observation.MIRROR_OBSERVATION_PERMUTATION,
                      biped_suite.observation.MIRROR_ACTION_PERMUTATION))
  replay = Replay(FAST['replay_size'], biped_suite.OBSERVATION_SIZE, biped_suite.ACTION_SIZE,
                  n_step=n_step, gamma=args.gamma)
  collector = Collector(loop.task_kwargs(args), 0, 100, symmetry_reward=symmetry == 'reward')
  schedule = loop.build_curriculum(args)
  updates = Updates(agent)

  def set_phase(phase):
    collector.set_phase(phase)
    agent.symmetry_loss_weight = phase.weights.omega_s if symmetry == 'loss' else 0.0

  step = 0
  set_phase(schedule.phase_at(0, total))
  collector.reset()
  collector.request(True, agent.actor_parameters)
  while step < total:
    obs, action, reward, next_obs, discount, last = unpack(collector.result())
    step += 1
    replay.add(obs, action, reward, next_obs, discount, last)
    if step >= starts:
      for _ in range(updates_per_step - 1):
        updates.update(*replay.sample(256))
      updates.prepare(*replay.sample(256))
      updates.start()
    if not last:
      collector.request(step < starts, agent.actor_parameters)
    if step >= starts:
      updates.finish()
    if last:
      set_phase(schedule.phase_at(step, total))
      collector.reset()
      collector.request(step < starts, agent.actor_parameters)
  collector.close()
  torch.testing.assert_close(trained.params.data, agent.params.data, rtol=0, atol=0)
  torch.testing.assert_close(trained.target_params.data, agent.target_params.data, rtol=0,
                             atol=0)
  if symmetry == 'loss':  # the run reached a phase with the mirror loss on
    assert agent.symmetry_loss_weight > 0


def test_the_collectors_numpy_actor_is_the_torch_actor():
  torch.manual_seed(3)
  actor = Actor(biped_suite.OBSERVATION_SIZE, biped_suite.ACTION_SIZE, 100)
  with torch.no_grad():
    actor.head.bias[biped_suite.ACTION_SIZE:] = torch.tensor([-9.0, 9.0])  # both clamp ends
  copy = ActorCopy(100)
  torch.from_numpy(copy.parameters).copy_(
      torch.cat([p.detach().reshape(-1) for p in actor.parameters()]))
  obs = torch.randn(5, biped_suite.OBSERVATION_SIZE)
  mean, log_std = copy.distribution(obs.numpy())
  expected_mean, expected_log_std = actor.distribution(obs)
  np.testing.assert_allclose(mean, expected_mean.detach().numpy(), rtol=0, atol=1e-6)
  np.testing.assert_allclose(log_std, expected_log_std.detach().numpy(), rtol=0, atol=1e-6)
  assert set(log_std[:, 0]) == {sac.LOG_STD_MIN} and set(log_std[:, 1]) == {sac.LOG_STD_MAX}


def test_the_collectors_actions_and_f_sym_rewards_are_the_torch_actors():
  """Twin collectors, with and without the f_sym reward, against the torch actor sampling
  from a twin of the collectors' noise generator."""
  torch.manual_seed(3)
  actor = Actor(biped_suite.OBSERVATION_SIZE, biped_suite.ACTION_SIZE, 100)
  parameters = torch.cat([p.detach().reshape(-1) for p in actor.parameters()])
  mirror = (torch.as_tensor(biped_suite.observation.MIRROR_OBSERVATION_PERMUTATION),
            torch.as_tensor(biped_suite.observation.MIRROR_ACTION_PERMUTATION))
  lp3 = curriculum.PAPER.phases[-1]
  assert lp3.weights.omega_s > 0
  collectors = [Collector({}, seed=5, hidden=100, symmetry_reward=on) for on in (True, False)]
  twin = torch.Generator().manual_seed(5)
  for collector in collectors:
    collector.set_phase(lp3)
    collector.reset()
  for i in range(30):
    uniform = i < 10
    (obs, action, reward, _, _, last), (_, plain_action, plain_reward, _, _, _) = [
        unpack(c.request(uniform, parameters) or c.result()) for c in collectors]
    with torch.no_grad():
      expected = (torch.rand(biped_suite.ACTION_SIZE, generator=twin) * 2 - 1 if uniform
                  else sample(actor, obs[None], generator=twin)[0])
      f = float(f_sym(actor, obs[None], *mirror)[0])
    torch.testing.assert_close(action, expected, rtol=0, atol=1e-5)
    torch.testing.assert_close(plain_action, action, rtol=0, atol=1e-6)  # 1 row, not 2
    bonus = rewards.support_scale(float(obs[-1]), True) * lp3.weights.omega_s * f
    assert f < 0 and reward - plain_reward == pytest.approx(bonus, abs=1e-5)
    if last:
      for collector in collectors:
        collector.reset()
  for collector in collectors:
    collector.close()


def test_gating_changes_no_training_number(tmp_path):
  """The gate loads policy files, which builds networks; the run's random state must not see it."""
  for gate_on in (True, False):
    run_in_process(tmp_path / str(gate_on), total_steps=400, eval_every=200, gate=gate_on)
  gated = checkpoint.load(str(tmp_path / 'True' / 'checkpoint.pt'))
  plain = checkpoint.load(str(tmp_path / 'False' / 'checkpoint.pt'))
  assert torch.equal(gated['torch_rng'], plain['torch_rng'])
  for key, value in plain['agent'].items():
    if isinstance(value, torch.Tensor):
      assert torch.equal(gated['agent'][key], value), key


def parse(*argv):
  """The `RunOptions` of an agents.train command line."""
  values = flags.FlagValues()
  options.define_flags(values)
  values(['agents.train', *argv])
  return options.from_flags(values)


def test_the_default_recipe_and_the_others_are_one_flag_apart_and_flags_override_them():
  default = options.RunOptions()
  assert parse('--workdir=w') == dataclasses.replace(default, workdir='w')
  assert parse('--workdir=w', '--recipe=paper') == dataclasses.replace(default, workdir='w',
                                                                       **options.PAPER)
  older = parse('--recipe=lp3_at_600k')
  assert (older.lr, older.phase_ends) == (3e-4, (150_000, 600_000))
  assert older == dataclasses.replace(default, lr=3e-4, phase_ends=(150_000, 600_000))
  assert (default.lr, default.phase_ends, options.PAPER['lr']) == (1e-3, (30_000, 120_000), 3e-4)
  assert options.recipe('paper')['phase_ends'] == () and default.total_steps == 3_000_000
  # A flag given wins over its recipe, even at the paper's value.
  assert parse('--forward_threshold=0').forward_threshold == 0.0
  assert parse('--symmetry=reward').symmetry == 'reward'
  assert parse('--recipe=paper', '--initial_speed=0.5').initial_speed == 0.5
  assert parse('--step_height_range=0,0.01').step_height_range == (0.0, 0.01)
  # The recipe's phase ends keep their shares of a run of another length; a flag still wins.
  assert parse('--total_steps=1000000').phase_ends == (10_000, 40_000)
  assert parse('--recipe=lp3_at_600k', '--total_steps=1000000').phase_ends == (50_000, 200_000)
  assert parse('--total_steps=900', '--phase_ends=100,200').phase_ends == (100, 200)
  assert parse('--recipe=paper', '--total_steps=900').phase_ends == ()
  # A start speed given replaces the recipe's range; both given are refused.
  assert parse('--initial_speed=0.5').initial_speed_range == ()
  with pytest.raises(ValueError, match='not both'):
    parse('--initial_speed=0.5', '--initial_speed_range=0,0.5')


def test_help_shows_the_defaults_that_a_bare_run_records():
  """Every option's default in --help is its value in a bare run's config.json."""
  result = subprocess.run([sys.executable, '-m', 'agents.train', '--help'], cwd=ROOT,
                          capture_output=True, text=True)  # absl's --help exits 1
  shown = {}  # flag: the default --help shows (None where it shows none)
  for block in result.stdout.split('\n  --')[1:]:
    default = re.search(r"\(default: '([^']*)'\)", block)
    shown[re.match(r'(?:\[no\])?(\w+):', block)[1]] = default and default[1]
  recorded = options.RunOptions().recorded()
  assert shown['recipe'] == 'default'
  for name, value in recorded.items():
    if value is None or isinstance(value, (bool, str)):
      assert shown[name] == (value if value is None else str(value).lower()
                             if isinstance(value, bool) else value), name
    elif isinstance(value, list):
      assert [float(v) for v in shown[name].split(',') if v] == value, name
    else:
      assert type(value)(shown[name]) == value, name


def test_run_options_refuse_bad_values_with_the_option_named(tmp_path):
  with pytest.raises(ValueError, match='curriculum must be one of'):
    options.RunOptions(curriculum='fast')
  with pytest.raises(ValueError, match='step_height_range is two numbers'):
    options.RunOptions(step_height_range=(0.01, 0.0))
  with pytest.raises(ValueError, match='omega_v_range is two numbers'):
    options.RunOptions(omega_v_range=(1.0,))
  with pytest.raises(ValueError):
    options.RunOptions(omega_v_range=('a', 'b'))
  result = subprocess.run([sys.executable, '-m', 'agents.train', '--workdir=unused',
                           '--step_height_range=0.02,0.01'], cwd=ROOT, capture_output=True,
                          text=True)
  assert result.returncode != 0 and 'step_height_range is two numbers' in result.stderr
  # Too short for the recipe's three phases: a usage error, and no workdir.
  result = subprocess.run([sys.executable, '-m', 'agents.train', f'--workdir={tmp_path}/w',
                           '--total_steps=10'], cwd=ROOT, capture_output=True, text=True)
  assert result.returncode != 0 and 'phase end steps must be positive' in result.stderr
  assert not os.path.exists(f'{tmp_path}/w')
  with pytest.raises(ValueError, match='not both'):
    options.RunOptions(initial_speed=0.3, initial_speed_range=(0.0, 0.5))
  with pytest.raises(ValueError, match='fall_penalty must be a finite number >= 0'):
    options.RunOptions(fall_penalty=-5.0)
  with pytest.raises(ValueError, match=r'actor_average_rate must be in \[0, 1\]'):
    options.RunOptions(actor_average_rate=1.5)
  with pytest.raises(ValueError, match='stop_at_gate .* needs the gate'):
    options.RunOptions(stop_at_gate=True, gate=False)


def test_recorded_options_name_every_result_and_speed_option_and_no_run_option():
  recorded = options.RunOptions(workdir='w', step_height_range=(0, 0.01)).recorded()
  assert 'workdir' not in recorded and 'checkpoint_every' not in recorded
  assert recorded['step_height_range'] == [0.0, 0.01] and recorded['collector'] == 'inline'
  assert set(options.TASK_OPTIONS) == {'hip_spring', 'k_hip', 'c_hip', 'initial_speed',
                                       'initial_leg_split', 'forward_threshold', 'normalise',
                                       'fall_penalty'}
  # A config written before an option existed reads back with the paper's value of it.
  old = {k: v for k, v in recorded.items() if k != 'low_command_probability'}
  assert options.from_recorded(old).low_command_probability == 0.0


def test_resume_continues_the_recorded_run_whatever_the_recipe(tmp_path):
  """--resume takes every option not given from the checkpoint: a run of the paper's recipe
  continues as one without --recipe=paper."""
  common = ['--learning_starts=100', '--checkpoint_every=100', '--eval_every=1000000',
            '--replay_size=5000', '--nogate', '--actor_gradients=inline']
  binary = [sys.executable, '-m', 'agents.train', f'--workdir={tmp_path}', *common]
  subprocess.run(binary + ['--recipe=paper', '--total_steps=200'], cwd=ROOT, check=True,
                 capture_output=True)
  subprocess.run(binary + ['--resume', '--total_steps=300'], cwd=ROOT, check=True,
                 capture_output=True)
  state = checkpoint.load(str(tmp_path / 'checkpoint.pt'))
  assert state['step'] == 300
  assert (state['config']['forward_threshold'], state['config']['initial_speed'],
          state['config']['low_command_probability']) == (0.0, 0.0, 0.0)
  result = subprocess.run(binary + ['--resume', '--total_steps=400', '--forward_threshold=0.3'],
                          cwd=ROOT, capture_output=True, text=True)
  assert result.returncode != 0 and 'forward_threshold' in result.stderr


def test_resume_reads_a_checkpoint_written_before_newer_options(tmp_path):
  """An older checkpoint: ranges as strings, and no key for options added since."""
  run_in_process(tmp_path, total_steps=200, step_height_range=(0.0, 0.01))
  path = str(tmp_path / 'checkpoint.pt')
  state = checkpoint.load(path)
  state['config']['step_height_range'] = ['0', '0.01']
  for name in ('low_command_probability', 'k_hip', 'c_hip', 'command_switch_from'):
    del state['config'][name]
  for phase in state['config']['phases']:
    del phase['command_switch_probability']
  del state['cpus']
  checkpoint.save(path, state)
  run_in_process(tmp_path, total_steps=300, resume=True, step_height_range=(0.0, 0.01))
  state = checkpoint.load(path)
  assert state['step'] == 300
  assert state['cpus'] == [loop.UNRECORDED, machine.cpu()]  # its first steps' CPU is unknown


def test_resume_gives_old_phases_the_runs_low_command_share(tmp_path):
  """A checkpoint from before phases had a low-command share: the run's was every phase's."""
  run_in_process(tmp_path, total_steps=200, low_command_probability=0.5)
  path = str(tmp_path / 'checkpoint.pt')
  state = checkpoint.load(path)
  for phase in state['config']['phases']:
    del phase['low_command_probability']
  checkpoint.save(path, state)
  run_in_process(tmp_path, total_steps=300, resume=True, low_command_probability=0.5)
  assert checkpoint.load(path)['step'] == 300
  with pytest.raises(ValueError, match='phases'):  # the share of LP3 alone is another run
    run_in_process(tmp_path, total_steps=400, resume=True, low_command_probability=0.5,
                   lp3_low_command_probability=0.2)


def test_flags_set_in_code_override_the_recipe():
  values = flags.FlagValues()
  options.define_flags(values)
  values(['agents.train'])
  values.forward_threshold = 0.0
  assert options.from_flags(values).forward_threshold == 0.0
  assert options.from_flags(values).low_command_probability == 0.5   # the recipe's, not given


@pytest.mark.parametrize('step, replay_size, restored, init_from, expected', [
    (0, 0, False, None, (100, 100)),        # a fresh run: random actions, then learning
    (200, 0, True, None, (300, 300)),       # resumed without its replay: refilled at random
    (200, 5000, True, None, (200, 200)),    # resumed with its replay: learning at once
    (0, 0, False, 'ckpt', (100, 0)),        # trained networks, no replay: the policy fills it
    (0, 5000, False, 'ckpt', (0, 0)),       # trained networks and their replay: learning at once
    (200, 5000, True, 'ckpt', (200, 0)),    # such a run resumed with its replay
])
def test_warm_up_before_learning(step, replay_size, restored, init_from, expected):
  args = options.RunOptions(learning_starts=100, init_from=init_from)
  assert loop.warm_up(args, step, replay_size, restored) == expected


@pytest.mark.parametrize('step, last, final, expected', [
    (250, 150, False, True),    # `every` (100) steps after the last
    (249, 150, False, False),
    (249, 150, True, True),     # the run's end, with steps since the last
    (249, 249, True, False),    # the run's end, just made
])
def test_due_every_so_many_steps_and_at_the_end(step, last, final, expected):
  assert loop.due(step, last, 100, final) == expected


def test_a_run_whose_second_processes_fail_to_start_closes_its_files(tmp_path, monkeypatch):
  closed = []
  close = loop.RunFiles.close
  monkeypatch.setattr(loop.RunFiles, 'close', lambda files: closed.append(1) or close(files))
  monkeypatch.setattr(loop, 'Stepper', mock.Mock(side_effect=RuntimeError('no worker')))
  with pytest.raises(RuntimeError, match='no worker'):
    loop.train(options.RunOptions(workdir=str(tmp_path), **FAST))
  assert closed == [1]
