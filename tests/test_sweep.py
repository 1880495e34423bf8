"""The Ray sweep runner: tables to training flags, a tiny sweep end to end, a killed trial
retried by Ray and resumed bit for bit, and a killed driver whose sweep continues."""

import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest
import torch
from absl import flags

from agents import train
from agents.records import checkpoint
from agents.sweeps import ray_sweep, summary
from agents.training import loop, options

pytest.importorskip('ray')

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# Small trials, the actor's half of the update inline (the same numbers as the default second
# process, test_train.py checks; its start would add about 3 s to every trial).
FAST = {'learning_starts': 100, 'checkpoint_every': 100, 'eval_every': 10**6,
        'replay_size': 5000, 'gate': False, 'actor_gradients': 'inline'}


def test_the_shipped_tables_give_valid_training_flags():
  ablations = ray_sweep.trials('ablations', [0, 1], steps=1000)
  assert list(ablations)[:2] == ['A-seed0', 'A-seed1'] and len(ablations) == 12
  assert ray_sweep.seed_major(ablations) == [f'{c}-seed{s}' for s in (0, 1) for c in 'ABCDEF']
  assert ablations['B-seed1'] == {'curriculum': 'scaled', 'normalise': False, 'seed': 1,
                                  'total_steps': 1000}
  assert ablations['D-seed0']['fixed_omega_v_range'] == '1.5,2.5'
  assert '--nonormalise' in ray_sweep.command('/w', ablations['B-seed0'])
  assert '--fixed_omega_v_range=0,2.5' in ray_sweep.command('/w', ablations['C-seed0'])
  for name in ray_sweep.SWEEPS:
    for trial_flags in ray_sweep.trials(name, [0], steps=600_000).values():
      for flag in trial_flags:
        assert flag in train.FLAGS, f'{name}: agents.train has no --{flag}'
      # Its command line parses into options whose curriculum builds.
      loop.build_curriculum(_trial_options(trial_flags))
  screens = ray_sweep.trials('time_to_gate', [0], steps=600_000)
  flat = _trial_options(screens['lr_1e-3_flat_ground-seed0'])
  assert (flat.step_height_range, flat.lr) == ((), 1e-3)
  crossq = screens['crossq-seed0']  # its own budget, with the screens' phase ends
  assert (crossq['total_steps'], crossq['phase_ends']) == (300_000, '30000,120000')
  assert screens['recipe-seed0']['total_steps'] == 600_000
  with pytest.raises(ValueError, match='unknown sweep'):
    ray_sweep.trials('nope', [0])
  with pytest.raises(ValueError, match=r"may not set \['normalise'\]"):
    ray_sweep.trials('ablations', [0], extra={'normalise': True})
  with pytest.raises(ValueError, match=r"may not set \['seed'\]"):
    ray_sweep.trials('seeds', [0], extra={'seed': 3})
  with pytest.raises(ValueError, match='no seeds'):
    ray_sweep.trials('seeds', [])


@pytest.mark.parametrize('study', ['studies/time_to_gate', 'studies/time_to_gate_confirm',
                                   'studies/time_to_gate_heldout', 'sweeps/ablations'])
def test_the_committed_studies_are_what_their_tables_run_today(study):
  """A sweep's table keeps giving the options its committed trials were run with, whatever
  the defaults have become since."""
  folder = os.path.join(ROOT, 'results', study)
  with open(os.path.join(folder, ray_sweep.SETTINGS)) as f:
    settings = json.load(f)
  table = ray_sweep.trials(settings['sweep'], settings['seeds'], settings['steps'],
                           settings['train_flags'])
  committed = [name for name in table if os.path.isdir(os.path.join(folder, name))]
  assert committed
  for name in committed:
    with open(os.path.join(folder, name, 'config.json')) as f:
      recorded = options.from_recorded(json.load(f))
    assert _defining(_trial_options(table[name])) == _defining(recorded), name


def _trial_options(trial_flags):
  """The `RunOptions` that a trial's `agents.train` command line parses into."""
  flag_values = flags.FlagValues()
  options.define_flags(flag_values)
  flag_values(ray_sweep.command('/w', trial_flags)[2:])
  return options.from_flags(flag_values)


def _defining(run_options):
  """The options that define what a run computes (not how fast, nor where it writes)."""
  return {name: value for name, value in run_options.recorded().items()
          if options.FIELDS[name].metadata['group'] == options.RESULT}


def tiny_sweep(monkeypatch, conditions):
  monkeypatch.setitem(ray_sweep.SWEEPS, 'tiny', {'base': dict(FAST), 'conditions': conditions})


def training_processes(workdir):
  found = []
  for pid in filter(str.isdigit, os.listdir('/proc')):
    try:
      with open(f'/proc/{pid}/cmdline', 'rb') as f:
        args = f.read().split(b'\0')
    except OSError:
      continue
    if b'agents.train' in args and f'--workdir={workdir}'.encode() in args:
      found.append(int(pid))
  return found


def test_a_sweep_resumes_after_an_option_is_added_only_at_its_paper_value(tmp_path):
  defaults = options.RunOptions().recorded()
  settings = {'sweep': 'seeds', 'seeds': [0], 'steps': None, 'train_flags': {},
              'defaults': defaults}
  ray_sweep.check_settings(str(tmp_path), {**settings, 'defaults': {
      k: v for k, v in defaults.items() if k != 'n_step'}})  # stored before n_step existed
  ray_sweep.check_settings(str(tmp_path), settings)  # n_step = 1, the paper's: the same sweep
  with pytest.raises(ValueError, match='other settings'):
    ray_sweep.check_settings(str(tmp_path), {**settings, 'defaults': {**defaults, 'n_step': 3}})
  with pytest.raises(ValueError, match='other settings'):
    ray_sweep.check_settings(str(tmp_path), {**settings, 'steps': 1000})


@pytest.mark.sweep
def test_a_sweep_runs_its_trials_retries_a_killed_one_to_the_uninterrupted_run_and_marks_a_failure(
    tmp_path, monkeypatch, capsys):
  # 'killed' and 'reference': the same flags (a condition's), the same seed; 'bad' fails at
  # once, every try.
  tiny_sweep(monkeypatch, {'killed': {'normalise': False}, 'reference': {'normalise': False},
                           'bad': {'hip_spring': 'nonsense'}})
  victim = str(tmp_path / 'killed-seed0')
  killed = []

  def kill_midway():
    deadline = time.time() + 300
    while time.time() < deadline and not killed:
      path = os.path.join(victim, 'checkpoint.pt')
      if os.path.exists(path) and checkpoint.load(path)['step'] >= 500:
        for pid in training_processes(victim):
          os.kill(pid, signal.SIGKILL)
          killed.append(pid)
      time.sleep(0.05)
  watcher = threading.Thread(target=kill_midway)
  watcher.start()
  start = time.monotonic()
  try:
    with pytest.raises(ray_sweep.SweepFailed, match='1 of 3 trials failed: bad-seed0'):
      ray_sweep.run_sweep('tiny', str(tmp_path), seeds=[0], steps=1000, retries=1, poll=1.0,
                          cpus_per_trial=1)  # side by side: less idle time
  finally:
    watcher.join()
  took = time.monotonic() - start
  assert killed, 'the trial was never killed'
  # The progress (and the summary) is refreshed once at the start and as each trial ends, not
  # at every poll.
  refreshes = capsys.readouterr().out.count('[sweep] reference-seed0:')
  assert refreshes <= 4 < took, (refreshes, took)
  results = {name: json.loads((tmp_path / name / ray_sweep.RESULT).read_text())
             for name in ('killed-seed0', 'reference-seed0')}
  assert results['killed-seed0']['steps'] == results['reference-seed0']['steps'] == 1000
  assert all(len(r['distances']) == 3 for r in results.values())
  config = json.loads((tmp_path / 'reference-seed0' / 'config.json').read_text())
  assert config['normalise'] is False and config['total_steps'] == 1000
  assert 'agents.train exited with' in json.loads(
      (tmp_path / 'bad-seed0' / ray_sweep.FAILED).read_text())['error']
  summary = (tmp_path / 'summary.md').read_text()
  assert '| reference | 0 | 1,000 |' in summary and summary.count('| failed |') == 1
  assert summary.count('| done |') == 2
  assert (tmp_path / 'fig13.png').read_bytes()[:4] == b'\x89PNG'
  assert 'resumed at step' in (tmp_path / 'killed-seed0' / 'train.log').read_text()
  a = checkpoint.load(str(tmp_path / 'killed-seed0' / 'checkpoint.pt'))['agent']
  b = checkpoint.load(str(tmp_path / 'reference-seed0' / 'checkpoint.pt'))['agent']
  assert set(a) == set(b)
  for key in a:
    if isinstance(a[key], torch.Tensor):
      assert torch.equal(a[key], b[key]), key
  # A rerun keeps the finished trials and tries the failed one again; other settings refuse.
  stamp = os.path.getmtime(tmp_path / 'reference-seed0' / 'checkpoint.pt')
  with pytest.raises(ray_sweep.SweepFailed, match='1 of 3 trials failed: bad-seed0'):
    ray_sweep.run_sweep('tiny', str(tmp_path), seeds=[0], steps=1000, retries=0, poll=1.0)
  assert os.path.getmtime(tmp_path / 'reference-seed0' / 'checkpoint.pt') == stamp
  assert json.loads((tmp_path / 'reference-seed0' / ray_sweep.RESULT).read_text()) == (
      results['reference-seed0'])
  with pytest.raises(ValueError, match='other settings'):
    ray_sweep.run_sweep('tiny', str(tmp_path), seeds=[0], steps=1100)


@pytest.mark.sweep
def test_a_killed_driver_restarts_and_continues_the_unfinished_trials(tmp_path):
  out = tmp_path / 'sweep'
  args = [sys.executable, '-m', 'agents.sweep', '--sweep=seeds', f'--out={out}',
          '--steps=800', '--seeds=0,1',
          '--train_flags=' + ','.join(f'{k}={v}' for k, v in FAST.items())]
  driver = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
  first, second = out / 'recipe-seed0', out / 'recipe-seed1'
  try:
    deadline = time.time() + 300
    while not ((first / ray_sweep.RESULT).exists() and (second / 'checkpoint.pt').exists()):
      assert time.time() < deadline and driver.poll() is None, 'the sweep did not get going'
      time.sleep(0.1)
    os.kill(driver.pid, signal.SIGKILL)
    driver.wait()
  finally:
    if driver.poll() is None:
      os.killpg(driver.pid, signal.SIGKILL)
  finished = (first / ray_sweep.RESULT).read_text()
  time.sleep(3)  # whatever the dead driver left running has stopped
  assert not training_processes(str(second))
  subprocess.run(args, cwd=ROOT, check=True, capture_output=True, timeout=600)
  assert (first / ray_sweep.RESULT).read_text() == finished          # kept, not rerun
  assert json.loads((second / ray_sweep.RESULT).read_text())['steps'] == 800
  assert 'resumed at step' in (second / 'train.log').read_text()
  assert summary.SUMMARY in os.listdir(out)


def test_summarise_lists_every_trial_before_any_runs_and_bad_flags_fail(tmp_path):
  def binary(*args):
    return subprocess.run([sys.executable, '-m', 'agents.sweep', *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
  done = binary('--sweep=ablations', f'--out={tmp_path}', '--seeds=0,1', '--summarise')
  assert done.returncode == 0, done.stderr[-500:]
  assert (tmp_path / 'summary.md').read_text().count('| pending |') == 12
  assert binary('--sweep=ablations', f'--out={tmp_path}', '--seeds=a').returncode != 0
  bad = binary('--sweep=ablations', f'--out={tmp_path}', '--train_flags=nonsense')
  assert bad.returncode != 0 and 'name=value' in bad.stderr


def test_a_finished_trial_without_its_checkpoint_shows_the_steps_and_wall_it_ended_with(
    tmp_path):
  trial = tmp_path / 'recipe-seed0'
  trial.mkdir()
  (trial / 'log.csv').write_text('step,episode_return\n590,1.0\n')  # its last episode's end
  table = {'recipe-seed0': {'seed': 0, 'total_steps': 600}}
  assert summary.snapshot(str(tmp_path), table)['recipe-seed0'][1] == 'running'
  (trial / ray_sweep.RESULT).write_text(json.dumps({'steps': 600, 'wall_s': 120.0}))
  result, state = summary.snapshot(str(tmp_path), table)['recipe-seed0']
  assert (result['steps'], result['wall_s'], state) == (600, 120.0, 'done')
  assert '| 600 | 2 min |' in summary.write_summary(str(tmp_path), table)


def test_the_figures_steps_ticks_read_in_thousands_and_millions():
  assert [summary.steps_label(x) for x in (0, 250_000, 1_500_000, 3e6)] == [
      '0', '250k', '1.5M', '3M']


def test_gate_progress_reads_the_furthest_stage_and_the_first_run_from_eval_csv():
  def rows(step, verdict, run_fell):
    return [{'step': str(step), 'omega_v': omega_v, 'gate': verdict,
             'fell': run_fell if omega_v == '2.5' else '1'} for omega_v in ('0', '1', '2.5')]
  evals = (rows(50, 'fail: walk (default), run (default)', '1')
           + rows(100, 'fail: run (default)', '0')
           + rows(150, 'fail: transition (default)', '0')
           + rows(200, 'fail: walk (default)', '1'))
  assert summary.gate_progress(evals) == {'furthest_stage': 'transition', 'past_steady': 1,
                                          'first_run_step': 100}
  assert summary.gate_progress(rows(50, 'pass', '0'))['furthest_stage'] == 'pass'
  assert summary.stage_reached('fail: steps walk (default), steps run (trained)') == 'steps'
  assert summary.gate_progress(rows(50, '', '1')) == {  # --nogate: no verdicts
      'furthest_stage': None, 'past_steady': 0, 'first_run_step': None}
