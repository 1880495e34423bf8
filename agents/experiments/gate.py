"""The gate: does one policy do what the paper claims? Pass/fail per criterion, with reasons.

`python -m agents.evaluate --policy=PATH` runs it. The criteria are fixed here, before any run is
judged (README, *Evaluating a policy: the gate*):

- walk: ω_v = 0 for 30 m, no fall, class walk (periodic DS, no flight), 0.4–0.8 m/s;
- run: ω_v = 2.5 for 30 m, no fall, class run (periodic flight, no DS), at least 1.8 m/s;
- sweep: 30 commands evenly over 0…2.93, 30 m each: no fall; the mean speed rising with ω_v:
  no command more than SPEED_DROP_TOLERANCE slower than the fastest lower command, and each
  third of the commands faster on average than the third below it (the detail says whether it
  rises strictly); walk at the lowest command and run at the highest;
- transitions: the three profiles with 0.6 s ramps, no fall, the commanded gait at the end;
- steps: every step height from 0 to the paper's (walk 10 mm, run 8 mm) by 1 mm crossed for
  30 m without a fall.

Every check runs from two starts: `default`, the initial state of `suite.load` (at rest, legs
split 0.2 rad), and `trained`, the policy's own training start from its sidecar; a policy
trained from the default start runs once. The checks are grouped in STAGES, cheapest first;
training's cheap form of the gate runs them stage by stage and stops at the first that fails
(`stop_early`), so that a policy that cannot yet walk costs a few trials.
"""

import dataclasses
import os
import shutil
import tempfile

import numpy as np
import torch

from agents import policy as policy_lib
from agents.experiments import trial_runner
from biped_suite import suite, tasks

DISTANCE = 30.0                                # [m] of every trial but the transitions
TIME_LIMIT = 90.0                              # [s]: slower than 1/3 m/s is a failure too
WALK_SPEED = (0.4, 0.8)                        # [m/s] at ω_v = 0
RUN_MIN_SPEED = 1.8                            # [m/s] at ω_v = 2.5
SWEEP_COMMANDS = tuple(np.round(np.linspace(0.0, 2.93, 30), 3))
SPEED_DROP_TOLERANCE = 0.15                    # [m/s] below the fastest of the lower commands
STEP_MAX_MM = {'walk': 10, 'run': 8}           # §3.4's largest steps crossed in the paper
COMMANDS = {'walk': suite.WALK_COMMAND, 'run': suite.RUN_COMMAND}
DEFAULT_START = {'initial_speed': tasks.INITIAL_SPEED, 'initial_leg_split': tasks.INITIAL_LEG_SPLIT}
SKIP = 2.0                                     # [s] of start-up left out of gait measures
STAGES = ('steady', 'transition', 'sweep', 'steps')  # cheapest first; 'steady' is the screen
# The stage of each `Check` the gate makes, by its name.
CHECK_STAGES = {'walk': 'steady', 'run': 'steady', 'transition': 'transition', 'sweep': 'sweep',
                'steps walk': 'steps', 'steps run': 'steps'}


@dataclasses.dataclass(frozen=True)
class Check:
  """One criterion judged from one start."""
  name: str
  start: str
  passed: bool
  detail: str


def starts(policy):
  """{start name: task kwargs}: the default start, and the policy's own if it differs."""
  options = trial_runner.environment_options(policy)
  trained = {k: options[k] for k in DEFAULT_START if k in options}
  result = {'default': dict(DEFAULT_START)}
  if {**DEFAULT_START, **trained} != DEFAULT_START:
    result['trained'] = {**DEFAULT_START, **trained}
  return result


def trials(start_kwargs, stages=STAGES):
  """The gate's `Trial`s of `stages`, stage by stage, each labelled with its check and start."""
  result = []
  for stage in stages:
    for start, kwargs in start_kwargs.items():
      def constant(check, omega_v):
        return trial_runner.Trial('command', dict(omega_v=omega_v, **kwargs),
                                  distance=DISTANCE, time_limit=TIME_LIMIT,
                                  label=dict(check=check, start=start, omega_v=omega_v))
      if stage == 'steady':
        result += [constant(name, COMMANDS[name]) for name in ('walk', 'run')]
      elif stage == 'transition':
        result += [trial_runner.transition_trial(p, kwargs, dict(check='transition', start=start))
                   for p in trial_runner.TRANSITIONS]
      elif stage == 'sweep':
        result += [constant('sweep', float(w)) for w in SWEEP_COMMANDS]
      elif stage == 'steps':
        result += [trial_runner.Trial(
            'stepped_terrain', dict(step_height=mm / 1000, command=COMMANDS[g], **kwargs),
            distance=DISTANCE, time_limit=TIME_LIMIT,
            label=dict(check='steps', start=start, commanded=g, step_height_mm=mm))
                   for g in ('walk', 'run') for mm in range(STEP_MAX_MM[g] + 1)]
      else:
        raise ValueError(f'unknown gate stage {stage!r}; valid: {STAGES}')
  return result


def outcome(row, trace):
  """A trial's row with what its check reads: reached and fell; and the gait class and mean
  speed (walk, run, sweep), or the final gait class (transition)."""
  if row['check'] == 'transition':
    return dict(row, final_gait=trial_runner.final_gait(trace)[0])
  if row['check'] == 'steps':
    return row
  return trial_runner.measure(row, trace, SKIP)


def _select(rows, check, start, expected, **match):
  """The rows of one check and start (and `match`); exactly `expected` of them, or the gate's
  trials and rows disagree and nothing may be judged."""
  found = [r for r in rows if r['check'] == check and r['start'] == start
           and all(r.get(k) == v for k, v in match.items())]
  if len(found) != expected:
    raise ValueError(f'{len(found)} rows for the {check} check from the {start} start '
                     f'({match}), not {expected}')
  return found


def _steady(rows, name, start):
  """The walk or run check from its single row."""
  (row,) = _select(rows, name, start, 1)
  problems = []
  if row['fell']:
    problems.append('fell')
  elif not row['reached']:
    problems.append(f'{row["distance"]:.1f} m in {TIME_LIMIT:g} s')
  if row['gait'] != name:
    problems.append(f'class {row["gait"]}')
  speed = row['mean_speed']
  if name == 'walk' and not WALK_SPEED[0] <= speed <= WALK_SPEED[1]:
    problems.append(f'{speed:.2f} m/s outside {WALK_SPEED[0]}–{WALK_SPEED[1]}')
  if name == 'run' and not speed >= RUN_MIN_SPEED:
    problems.append(f'{speed:.2f} m/s below {RUN_MIN_SPEED}')
  ok = f'{DISTANCE:g} m, {row["gait"]}, {speed:.2f} m/s'
  return Check(name, start, not problems, '; '.join(problems) or ok)


def _sweep(rows, start):
  rows = sorted(_select(rows, 'sweep', start, len(SWEEP_COMMANDS)), key=lambda r: r['omega_v'])
  problems = []
  failed = [r['omega_v'] for r in rows if not trial_runner.success(r)]
  if failed:
    problems.append(f'{len(failed)} of {len(rows)} short of {DISTANCE:g} m or fell '
                    f'(ω_v = {", ".join(f"{w:g}" for w in failed[:5])}'
                    f'{", …" if len(failed) > 5 else ""})')
  speeds = np.array([r['mean_speed'] for r in rows])
  below_best = np.maximum.accumulate(speeds) - speeds
  if np.any(below_best > SPEED_DROP_TOLERANCE):
    i = int(np.argmax(below_best))
    problems.append(f'at ω_v = {rows[i]["omega_v"]:g}, {below_best[i]:.2f} m/s slower than '
                    'at a lower command')
  thirds = [float(np.mean(part)) for part in np.array_split(speeds, 3)]
  if not thirds[0] < thirds[1] < thirds[2]:
    problems.append('mean speed by thirds of the commands not rising: '
                    + ' / '.join(f'{t:.2f}' for t in thirds) + ' m/s')
  drops = -np.diff(speeds)
  if rows[0]['gait'] != 'walk':
    problems.append(f'class {rows[0]["gait"]} at ω_v = {rows[0]["omega_v"]:g}')
  if rows[-1]['gait'] != 'run':
    problems.append(f'class {rows[-1]["gait"]} at ω_v = {rows[-1]["omega_v"]:g}')
  rising = 'strictly rising' if np.all(drops < 0) else f'rising, {int(np.sum(drops >= 0))} dips'
  ok = f'{len(rows)} commands, {speeds.min():.2f}–{speeds.max():.2f} m/s, {rising}'
  return Check('sweep', start, not problems, '; '.join(problems) or ok)


def _transitions(rows, start):
  problems = []
  for r in _select(rows, 'transition', start, len(trial_runner.TRANSITIONS)):
    want = trial_runner.TRANSITIONS[r['profile']]
    if r['fell']:
      problems.append(f'{r["profile"]}: fell')
    elif r['final_gait'] != want:
      problems.append(f'{r["profile"]}: ends in {r["final_gait"]}, not {want}')
  return Check('transition', start, not problems,
               '; '.join(problems) or f'{len(trial_runner.TRANSITIONS)} profiles, commanded gaits')


def _steps(rows, start, name):
  rows = sorted(_select(rows, 'steps', start, STEP_MAX_MM[name] + 1, commanded=name),
                key=lambda r: r['step_height_mm'])
  failed = [r['step_height_mm'] for r in rows if not trial_runner.success(r)]
  detail = (f'fails at {", ".join(map(str, failed))} mm' if failed
            else f'0–{STEP_MAX_MM[name]} mm crossed')
  return Check(f'steps {name}', start, not failed, detail)


def judge(rows):
  """The `Check`s of the gate's trial rows (see `outcome`): those of every stage and start the
  rows hold, stage by stage."""
  judges = {'steady': lambda start: [_steady(rows, 'walk', start), _steady(rows, 'run', start)],
            'transition': lambda start: [_transitions(rows, start)],
            'sweep': lambda start: [_sweep(rows, start)],
            'steps': lambda start: [_steps(rows, start, 'walk'), _steps(rows, start, 'run')]}
  stage_of = {'walk': 'steady', 'run': 'steady'}
  present = {stage_of.get(r['check'], r['check']) for r in rows}
  checks = []
  for stage in (s for s in STAGES if s in present):
    for start in dict.fromkeys(r['start'] for r in rows):
      checks += judges[stage](start)
  return checks


def evaluate(policy_path, workers=2, stages=STAGES, stop_early=False):
  """(checks, passed) of the policy file at `policy_path` over `stages`; with `stop_early`,
  the stages after the first that fails are not run (and the gate fails)."""
  checks, passed, _ = evaluate_rows(policy_path, workers, stages, stop_early)
  return checks, passed


def evaluate_rows(policy_path, workers=2, stages=STAGES, stop_early=False):
  """`evaluate`, and the trials' rows it judged (see `outcome`)."""
  if not stages:
    raise ValueError(f'no gate stages; valid: {STAGES}')
  with trial_runner.TrialRunner(policy_path, workers) as runner:
    start_kwargs = starts(runner.policy)
    rows = []
    for group in ([[s] for s in stages] if stop_early else [list(stages)]):
      results = runner.run(trials(start_kwargs, group), f'gate: {", ".join(group)}')
      rows += [outcome(row, trace) for row, trace in results]
      checks = judge(rows)
      if stop_early and not all(c.passed for c in checks):
        return checks, False, rows
  return checks, all(c.passed for c in checks), rows


def evaluate_actor(actor, config, workers=2, stages=STAGES, stop_early=False, folder=None):
  """`evaluate` on an `agents.learner.sac.Actor` in memory with the sidecar `config` of its run,
  through a policy file in a temporary folder (made in `folder` if given). torch's random state
  is kept apart (loading the policy file builds networks, which draws from it), so that gating
  an actor during training changes no training number."""
  folder = tempfile.mkdtemp(dir=folder, prefix='.gate-')
  try:
    path = os.path.join(folder, 'candidate.safetensors')
    policy_lib.save(path, actor, config)
    with torch.random.fork_rng(devices=[]):
      return evaluate(path, workers, stages, stop_early)
  finally:
    shutil.rmtree(folder)


def table(checks):
  """The checks as a Markdown table."""
  lines = ['| check | start | result | detail |', '|---|---|---|---|']
  lines += [f'| {c.name} | {c.start} | {"pass" if c.passed else "FAIL"} | {c.detail} |'
            for c in checks]
  return '\n'.join(lines)
