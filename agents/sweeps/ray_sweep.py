"""The sweeps' tables (SWEEPS) and their runner on Ray (`python -m agents.sweep` runs it).

A sweep is a table of conditions, each a few `agents.train` flags; a trial is one condition at
one seed, run as the training binary itself (`python -m agents.train --resume`) in its own
folder `OUT/<condition>-seed<k>/`. Ray schedules the trials, as many at once as the CPUs allow,
and retries a trial whose process dies; it then resumes from its last checkpoint. A finished
trial leaves `result.json`. Results: `OUT/summary.md` and `OUT/fig13.png`
(`agents.sweeps.summary`), refreshed as trials finish and every 10 minutes.
"""

import ctypes
import json
import os
import signal
import subprocess
import sys
import time

from agents.records import atomic
from agents.sweeps import findings, summary
from agents.sweeps.summary import FAILED, RESULT
from agents.training import options

# Each condition's flags, added to the sweep's `base` and the command's --steps and --seed; a
# condition that sets its own `total_steps` keeps it over --steps.
SWEEPS = {
    'seeds': {'base': {}, 'conditions': {'recipe': {}}},
    # What brings the gate sooner: the recipe lp3_at_600k and one change each, then changes to
    # the best of those, every trial ended at its first gate pass (BUILD_NOTES, "Time to the
    # gate").
    'time_to_gate': {'base': {'recipe': 'lp3_at_600k', 'stop_at_gate': True}, 'conditions': {
        'recipe': {},
        'lr_1e-3': {'lr': 1e-3},
        'n_step_3': {'n_step': 3},
        'autotune': {'autotune': True},
        'lp3_from_60k': {'phase_ends': '30000,60000'},
        'critic_layer_norm': {'critic_layer_norm': True},
        # The third round, on lr_1e-3 (BUILD_NOTES: "Candidates, third round").
        'lr_1e-3_n_step_3': {'lr': 1e-3, 'n_step': 3},
        'lr_1e-3_switch_0.8': {'lr': 1e-3, 'command_switch_probability': 0.8},
        'lr_1e-3_flat_ground': {'lr': 1e-3, 'step_height_range': ''},
        'updates_per_step_2': {'updates_per_step': 2},
        # One process, both cores to torch; a budget of what 1 h of training buys at its speed.
        'crossq': {'crossq': True, 'threads': 2, 'total_steps': 300_000,
                   'phase_ends': '30000,120000'},
    }},
    # The best screen on more seeds, LP3 from 120k as in the screens, each trial ended at its
    # first pass (BUILD_NOTES, "Time to the gate": seeds 0-2, then seeds 3 and 4 held out).
    'time_to_gate_confirm': {'base': {'stop_at_gate': True, 'phase_ends': '30000,120000'},
                             'conditions': {'lr_1e-3': {'lr': 1e-3}}},
    # Fig. 13 with the paper's definitions: A the recipe; B without 1/(1+ω_v); C, D a fixed ω_v
    # range in LP1 and LP2; E without LP2; F without LP1.
    # Each trial ends with one full gate run on its final policy, for its outcome in the
    # paper's terms (agents.sweeps.findings).
    'ablations': {'base': {'curriculum': 'scaled'}, 'final_gate': True, 'conditions': {
        'A': {},
        'B': {'normalise': False},
        'C': {'fixed_omega_v_range': '0,2.5'},
        'D': {'fixed_omega_v_range': '1.5,2.5'},
        'E': {'without_lp2': True},
        'F': {'without_lp1': True},
    }},
    # The hip springs (Table 1: k_hip = 25 N·m/rad, c_hip = 2 N·m·s/rad, leg to hip).
    'hip_spring': {'base': {'curriculum': 'scaled'}, 'conditions': {
        'leg_to_hip': {},
        'leg_to_leg': {'hip_spring': 'leg_to_leg'},
        'k_hip_12.5': {'k_hip': 12.5},
        'k_hip_50': {'k_hip': 50.0},
        'c_hip_0.5': {'c_hip': 0.5},
    }},
}
SETTINGS = 'sweep.json'  # the command's settings, checked on a re-run
SUMMARY_REFRESH_S = 600.0  # [s] between summaries while no trial ends
_PR_SET_PDEATHSIG = 1


def trials(sweep, seeds, steps=None, extra=None):
  """{trial name: agents.train flags (name: value)} of `sweep` at `seeds`."""
  if sweep not in SWEEPS:
    raise SweepSettingsError(f'unknown sweep {sweep!r}; valid: {sorted(SWEEPS)}')
  if not seeds:
    raise SweepSettingsError('no seeds')
  table = SWEEPS[sweep]
  result = {}
  for condition, condition_flags in table['conditions'].items():
    clash = sorted(set(extra or {}) & ({'seed', 'total_steps'} | set(table['base'])
                                       | set(condition_flags)))
    if clash:
      raise SweepSettingsError(f'--train_flags may not set {clash}: the sweep {sweep!r} sets them '
                       f'(condition {condition!r}, or --seeds / --steps)')
    for seed in seeds:
      trial_flags = {**table['base'], **condition_flags, **(extra or {}), 'seed': int(seed)}
      if steps is not None and 'total_steps' not in condition_flags:
        trial_flags['total_steps'] = int(steps)
      result[f'{condition}-seed{int(seed)}'] = trial_flags
  return result


def seed_major(table):
  """The trials of `table` in the order they are started: every condition's first seed, then
  every condition's second, and so on, so that a sweep stopped part way has read each
  condition on the same seeds."""
  return sorted(table, key=lambda name: table[name]['seed'])  # stable: conditions keep order


def command(workdir, trial_flags):
  """The `agents.train` command line of one trial."""
  args = [sys.executable, '-m', 'agents.train', f'--workdir={workdir}', '--resume']
  for name, value in trial_flags.items():
    if isinstance(value, bool):
      args.append(f'--{name}' if value else f'--no{name}')
    else:
      args.append(f'--{name}={value}')
  return args


def _die_with(parent):
  """A `preexec_fn`: the child gets SIGKILL when `parent` (the Ray worker) dies, and exits at
  once if it has already. `prctl` is looked up here, in the parent: no dlopen after a fork."""
  prctl = ctypes.CDLL(None, use_errno=True).prctl

  def set_up():
    prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:
      os._exit(1)  # pylint: disable=protected-access
  return set_up


class TrialFailed(RuntimeError):
  """A trial's training exited with an error; Ray retries it, and it resumes."""


class SweepSettingsError(ValueError):
  """A sweep asked for with settings it cannot have: an unknown sweep, no seeds, a flag its
  table sets, or a folder that holds another sweep."""


class SweepFailed(RuntimeError):
  """Some trials failed after all their retries; the others ran to their end."""


def run_trial(workdir, trial_flags, final_gate=False, workers=2):
  """Runs one trial to its end (or finds it finished), then with `final_gate` the full gate on
  its final policy (`findings.run_final_gate`, on `workers` processes) unless it has run, and
  returns its result."""
  done = os.path.join(workdir, RESULT)
  gated = not final_gate or os.path.exists(os.path.join(workdir, findings.FINAL_GATE))
  if os.path.exists(done) and gated:
    with open(done) as f:
      return json.load(f)
  if not os.path.exists(done):
    os.makedirs(workdir, exist_ok=True)
    if os.path.exists(os.path.join(workdir, FAILED)):
      os.remove(os.path.join(workdir, FAILED))  # a re-run tries it again
    with open(os.path.join(workdir, 'train.log'), 'a') as log:
      code = subprocess.run(command(workdir, trial_flags), stdout=log, stderr=subprocess.STDOUT,
                            preexec_fn=_die_with(os.getpid()), check=False).returncode
    if code != 0:
      raise TrialFailed(f'{workdir}: agents.train exited with {code} (train.log)')
  if not gated:
    try:
      findings.run_final_gate(workdir, workers)
    except Exception as e:  # Ray retries a TrialFailed; the trial's training is kept
      raise TrialFailed(f'{workdir}: its final gate failed: {e}') from e
  result = summary.trial_result(workdir)
  atomic.write_json(done, result)
  return result


def check_settings(out, settings):
  """Writes the sweep's settings into `out`, or checks them against a re-run's. Options that
  the stored defaults lack (added since) take the paper's value, as a recorded run's do
  (`options.from_recorded`)."""
  path = os.path.join(out, SETTINGS)
  settings = json.loads(json.dumps(settings))  # as they read back: tuples become lists
  if os.path.exists(path):
    with open(path) as f:
      stored = json.load(f)
    if 'defaults' in stored:
      paper = json.loads(json.dumps(options.from_recorded({}).recorded()))
      stored['defaults'] = {**{k: paper[k] for k in settings.get('defaults', {})
                               if k not in stored['defaults']}, **stored['defaults']}
    if stored != settings:
      raise SweepSettingsError(f'{out} holds a sweep with other settings ({stored}); use '
                               'another --out')
  else:
    atomic.write_json(path, settings)


def run_sweep(sweep, out, seeds, steps=None, extra=None, address=None, cpus_per_trial=2,
              retries=3, poll=30.0, refresh=SUMMARY_REFRESH_S):
  """Runs every unfinished trial of `sweep` on Ray; returns {trial name: result}. A trial
  that fails after its retries is marked `failed.json` and the others go on; then
  `SweepFailed` names the failed ones. The summary and the progress lines are rewritten when a
  trial ends and every `refresh` seconds between (reading every trial's logs and drawing the
  figure takes CPU from the trials)."""
  import ray  # pylint: disable=import-outside-toplevel  (the optional extra)
  out = os.path.abspath(out)
  table = trials(sweep, seeds, steps, extra)
  os.makedirs(out, exist_ok=True)
  check_settings(out, {'sweep': sweep, 'seeds': [int(s) for s in seeds], 'steps': steps,
                       'train_flags': extra or {}, 'defaults': options.RunOptions().recorded()})
  if address is None:
    ray.init(include_dashboard=False, num_cpus=os.cpu_count(), log_to_driver=False)
  else:
    ray.init(address=address, include_dashboard=False, log_to_driver=False)
  try:
    remote = ray.remote(num_cpus=cpus_per_trial, max_retries=retries,
                        retry_exceptions=[TrialFailed])(run_trial)
    final_gate = SWEEPS[sweep].get('final_gate', False)
    workers = max(1, int(cpus_per_trial))
    pending = {remote.remote(os.path.join(out, name), table[name], final_gate, workers): name
               for name in seed_major(table)}
    results, failed = {}, {}
    refreshed = None
    while pending:
      ready, _ = ray.wait(list(pending), timeout=poll)
      for ref in ready:
        name = pending.pop(ref)
        try:
          results[name] = ray.get(ref)
        except ray.exceptions.RayError as e:  # its retries are spent, or Ray gave it up
          failed[name] = str(e).strip().splitlines()[-1]
          atomic.write_json(os.path.join(out, name, FAILED), {'error': failed[name]})
      if ready or refreshed is None or time.monotonic() - refreshed >= refresh:
        states = summary.snapshot(out, table)
        summary.write_summary(out, table, states)
        print(summary.progress_lines(table, states), flush=True)
        refreshed = time.monotonic()
  finally:
    ray.shutdown()
  if failed:
    raise SweepFailed(f'{len(failed)} of {len(table)} trials failed: ' + '; '.join(
        f'{name}: {error}' for name, error in failed.items()))
  return results
