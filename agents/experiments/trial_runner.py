"""A trial of a policy on one task, the worker pool that runs many, and staged output.

A `Trial` names a task, its options, a distance goal and a time limit; `run_trial` runs it
from the initial state the policy was trained with and returns its row and trace. Every
experiment of §3, and the gate, is a list of trials.
"""

import contextlib
import dataclasses
import multiprocessing
import os
import shutil
import tempfile
import time

import numpy as np

from agents import policy as policy_lib
from agents.episode import hip_x, run_episode
from agents.records.progress import ProgressLine
from biped_suite import gait, suite
from biped_suite.trace import Recorder


class ExperimentError(ValueError):
  """Bad input to an experiment: nothing is written."""


# The gait each transition profile ends in: the class of its final command.
TRANSITIONS = {profile: 'run' if suite.transition_knots(profile)[-1][1] == suite.RUN_COMMAND
               else 'walk' for profile in suite.TRANSITION_PROFILES}
FINAL_WINDOW = 8.0  # [s] at the end of a transition trial, all after its last ramp: final gait


@dataclasses.dataclass(frozen=True)
class Trial:
  """One rollout: a task, a distance goal [m] counted from time `goal_from` [s], a time limit [s],
  a seed. The rollout stops early once the goal is reached."""
  task: str
  task_kwargs: dict
  distance: float = float('inf')
  goal_from: float = 0.0
  time_limit: float = 90.0
  seed: int = 0
  label: dict = dataclasses.field(default_factory=dict)  # copied into the result row


_POLICY = None


def _load_worker_policy(path):
  global _POLICY
  import torch  # pylint: disable=g-import-not-at-top
  torch.set_num_threads(1)
  _POLICY = policy_lib.load(path)


def environment_options(policy):
  """The task options a policy was trained with (initial state, hip springs, reward reading),
  from its sidecar; experiments run from that initial state, as §3.1 does ("from the initial
  state"). Built-in policies have none."""
  config = policy.meta.get('config', {})
  return {name: config[name] for name in suite.COMMON_TASK_KWARGS if name in config}


def run_trial(trial, policy=None):
  """(label + Episode fields, Trace) of one `Trial` with `policy` (default: the worker's)."""
  policy = policy or _POLICY
  kwargs = {**environment_options(policy), **trial.task_kwargs}
  env = suite.load('passive_biped', trial.task, task_kwargs=dict(random=trial.seed, **kwargs),
                   environment_kwargs={'time_limit': trial.time_limit})
  recorder = Recorder()
  origin = []  # hip x when the goal starts counting

  def reached(e):
    if not origin and e.physics.time() >= trial.goal_from - 1e-9:
      origin.append(hip_x(e))
    return bool(origin) and hip_x(e) - origin[0] >= trial.distance

  episode = run_episode(env, policy, until=reached, recorder=recorder)
  covered = episode.distance - origin[0] if origin else 0.0
  env.close()
  row = dict(trial.label, distance=episode.distance, duration=episode.duration,
             fell=int(episode.fell), covered=covered, reached=int(covered >= trial.distance))
  return row, recorder.trace()


def success(row):
  """1 if a trial's result `row` covered its distance without a fall, else 0."""
  return int(row['reached'] and not row['fell'])


class TrialRunner:
  """Runs lists of trials of one policy file on `workers` processes (1: in this one), each
  process loading the policy once; `policy` is this process's copy (its sidecar, for options).
  A context manager: leaving it ends the pool."""

  def __init__(self, policy_path, workers):
    self.policy = policy_lib.load(policy_path)
    self._pool = None
    if workers != 1:  # a trainer, with torch threads and worker processes, asks for 1: no fork
      self._pool = multiprocessing.get_context('fork').Pool(
          workers, initializer=_load_worker_policy, initargs=(policy_path,))

  def run(self, trials, name):
    """The (row, trace) of each of `trials`, in input order, showing progress as `name`."""
    results = [None] * len(trials)
    start = time.time()
    progress = ProgressLine(every=2.0)
    if self._pool is None:
      jobs = ((i, run_trial(trial, self.policy)) for i, trial in enumerate(trials))
    else:
      jobs = self._pool.imap_unordered(_indexed_trial, list(enumerate(trials)))
    for done, (i, result) in enumerate(jobs, 1):
      results[i] = result
      progress.show(f'[{name}] {done}/{len(trials)} trials, {time.time() - start:.0f} s',
                    force=done == len(trials))
    progress.close()
    return results

  def __enter__(self):
    return self

  def __exit__(self, *exc):
    if self._pool is not None:
      self._pool.terminate()
      self._pool.join()


def run_trials(trials, policy_path, workers, name):
  """`TrialRunner.run` of `trials` on a runner of its own."""
  with TrialRunner(policy_path, workers) as runner:
    return runner.run(trials, name)


def _indexed_trial(item):
  i, trial = item
  return i, run_trial(trial)


def measure(row, trace, skip):
  """`row` plus the gait summary of `trace` after `skip` seconds (NaNs when too short)."""
  try:
    summary = dataclasses.asdict(gait.summarise(trace, skip))
  except ValueError:
    summary = {field.name: float('nan') for field in dataclasses.fields(gait.Summary)}
    summary['gait'] = 'none'
  summary.pop('distance')
  summary.pop('duration')
  return {**row, **summary}


def ramps(profile):
  """The number of ω_v ramps of a transition `profile`, by its definition in the suite."""
  return len(suite.transition_knots(profile)) // 2


def last_ramp_start(profile, ramp_start=suite.RAMP_START, ramp_duration=suite.RAMP_DURATION):
  """[s] at which the last ramp of a transition `profile` starts, by its definition in the
  suite (`suite.transition_knots`): what a trial needs before it runs."""
  return suite.transition_knots(profile, ramp_start, ramp_duration)[-2][0]


def ramp_starts(trace):
  """Indices of the control steps at which a ramp of the recorded command ω_v starts: the
  last step at the old value."""
  changes = np.diff(trace.omega_v) != 0
  return np.flatnonzero(changes[1:] & ~changes[:-1]) + 1


def transition_trial(profile, task_kwargs=None, label=None):
  """A `Trial` of a transition `profile` that ends 10 s after its last ramp starts
  (`task_kwargs` may move the ramps: `ramp_start`, `ramp_duration` [s])."""
  task_kwargs = {'profile': profile, **(task_kwargs or {})}
  ramps_at = {k: task_kwargs[k] for k in ('ramp_start', 'ramp_duration') if k in task_kwargs}
  return Trial('transition', task_kwargs,
               time_limit=last_ramp_start(profile, **ramps_at) + 10.0,
               label={'profile': profile, **(label or {})})


def final_gait(trace):
  """The gait class of a transition trace's last FINAL_WINDOW seconds, all after its ramps."""
  final = trace.time >= trace.time[-1] - FINAL_WINDOW
  return gait.classify(trace.contacts[final]), final


@contextlib.contextmanager
def staged(out):
  """A temporary folder beside `out` whose files move into `out` only if the block succeeds."""
  parent = os.path.dirname(os.path.abspath(out))
  os.makedirs(parent, exist_ok=True)
  stage = tempfile.mkdtemp(dir=parent, prefix='.rollout-')
  try:
    yield stage
    os.makedirs(out, exist_ok=True)
    for entry in os.listdir(stage):
      target = os.path.join(out, entry)
      if os.path.isdir(target):
        shutil.rmtree(target)
      os.replace(os.path.join(stage, entry), target)
  finally:
    shutil.rmtree(stage, ignore_errors=True)
