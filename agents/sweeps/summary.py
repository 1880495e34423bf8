"""A sweep's results from its trial folders: `summary.md` (one row per trial) and `fig13.png`
(a panel per condition of the episode return against steps, mean and range over seeds, with
the gate passes marked, in Fig. 13's layout).

Reads only what `agents.train` writes (`checkpoint.pt`, `log.csv`, `eval.csv`, `best.json`),
so it works while trials run and on finished sweeps alike; it does not need Ray.
"""

import json
import os

import numpy as np

from agents import learning_curve
from agents.experiments.gate import CHECK_STAGES, STAGES
from agents.records import checkpoint
from agents.records.atomic import write_atomically
from agents.sweeps import findings
from biped_suite import suite

SUMMARY = 'summary.md'
FIGURE = 'fig13.png'
RESULT = 'result.json'   # a finished trial's marker and summary
FAILED = 'failed.json'   # a trial whose retries are spent: its last error
FINAL_EPISODES = 20      # the final return is the mean of the last this many episodes
CURVE_BINS = 50          # steps bins of a learning curve


def _rows(workdir, name):
  path = os.path.join(workdir, name)
  return learning_curve.read(path) if os.path.exists(path) else []


def trial_result(workdir):
  """What `summary.md` says of one trial folder (finished or not)."""
  episodes = _rows(workdir, 'log.csv')
  evals = _rows(workdir, 'eval.csv')
  saved = os.path.join(workdir, checkpoint.CHECKPOINT)
  state = checkpoint.load(saved) if os.path.exists(saved) else {}
  logged = int(episodes[-1]['step']) if episodes else 0  # ahead of the last checkpoint
  result = {'steps': max(int(state.get('step', 0)), logged),
            'wall_s': float(state.get('wall_s', 0.0)),
            'final_return': (float(np.mean([float(r['episode_return'])
                                            for r in episodes[-FINAL_EPISODES:]]))
                             if episodes else None),
            'gate': False, 'time_to_gate': None, 'distances': {}, **gate_progress(evals)}
  if evals:
    last = evals[-1]['step']
    result['distances'] = {r['omega_v']: float(r['distance']) for r in evals
                           if r['step'] == last}
  best = os.path.join(workdir, 'best.json')
  if os.path.exists(best):
    with open(best) as f:
      result.update(gate=True, time_to_gate=json.load(f).get('time_to_gate'))
  final = os.path.join(workdir, findings.FINAL_GATE)
  if os.path.exists(final):  # Fig. 13's sweep: the trial's outcome in the paper's terms
    with open(final) as f:
      result['outcome'] = findings.trial_outcome(json.load(f), episodes, evals,
                                                 result['time_to_gate'])
  return result


def stage_reached(verdict):
  """The gate stage at which one evaluation's verdict stopped (`pass` if none), or None
  where the gate did not run (an empty cell)."""
  if verdict == 'pass':
    return 'pass'
  if not verdict.startswith('fail: '):
    return None
  names = [check.rsplit(' (', 1)[0] for check in verdict[len('fail: '):].split(', ')]
  stages = [CHECK_STAGES[name] for name in names if name in CHECK_STAGES]
  return min(stages, key=STAGES.index) if stages else None


def gate_progress(evals):
  """How far a run's actors got towards the gate, from eval.csv's rows: the furthest stage
  any evaluation reached (`pass` when one passed), the evaluations past its walk and run, and
  the first step at which the run's evaluation (ω_v = 2.5) went its whole episode without a
  fall."""
  order = (*STAGES, 'pass')
  reached = [stage_reached(r['gate']) for r in evals if r['omega_v'] == evals[0]['omega_v']]
  reached = [s for s in reached if s is not None]
  runs = [int(r['step']) for r in evals
          if float(r['omega_v']) == suite.RUN_COMMAND and r['fell'] == '0']
  return {'furthest_stage': max(reached, key=order.index) if reached else None,
          'past_steady': sum(s != 'steady' for s in reached),
          'first_run_step': runs[0] if runs else None}


def snapshot(out, table):
  """{trial name: (its `trial_result`, its state: done, failed, running or pending)} of every
  trial of `table` ({name: flags}) under `out`, read once for the summary and the progress."""
  states = {}
  for name in table:
    workdir = os.path.join(out, name)
    r = trial_result(workdir)
    done = os.path.join(workdir, RESULT)
    finished = os.path.exists(done)
    if finished:  # its steps and wall time as it ended: a committed trial keeps no checkpoint
      with open(done) as f:
        r.update(json.load(f))
    states[name] = (r, 'done' if finished
                    else 'failed' if os.path.exists(os.path.join(workdir, FAILED))
                    else 'running' if r['steps'] else 'pending')
  return states


def summary_lines(table, states):
  """The Markdown table of every trial of `table`, from its `snapshot`."""
  lines = ['| condition | seed | steps | wall | gate | time to gate | furthest gate stage | '
           'evaluations past walk and run | first 10 s run at ω_v = 2.5 [steps] | final return | '
           'distance ω_v = 0 / 1 / 2.5 [m] | state |', '|---' * 12 + '|']
  for name, trial_flags in table.items():
    r, state = states[name]
    gate = r['time_to_gate']
    to_gate = f'{gate["steps"]:,} steps, {gate["wall_s"] / 60:.0f} min' if gate else '–'
    distances = ' / '.join(f'{v:.1f}' for v in r['distances'].values()) or '–'
    final = f'{r["final_return"]:.1f}' if r['final_return'] is not None else '–'
    first_run = f'{r["first_run_step"]:,}' if r['first_run_step'] is not None else '–'
    lines.append(f'| {findings.condition_of(name)} | {trial_flags["seed"]} | {r["steps"]:,} | '
                 f'{r["wall_s"] / 60:.0f} min | {"pass" if r["gate"] else "–"} | {to_gate} | '
                 f'{r["furthest_stage"] or "–"} | {r["past_steady"]} | {first_run} | '
                 f'{final} | {distances} | {state} |')
  return lines


def progress_lines(table, states):
  """One line per trial of `table`, from its `snapshot`: steps so far, and state."""
  return '\n'.join(f'[sweep] {name}: {states[name][0]["steps"]:,} / '
                   f'{trial_flags.get("total_steps", "default")} steps, {states[name][1]}'
                   for name, trial_flags in table.items())


def _binned_returns(runs):
  """(bin centres, (runs, bins) mean episode returns) of `runs` (log.csv rows each) on one
  steps grid; bins where no run ended an episode are left out."""
  top = max(int(r[-1]['step']) for r in runs)
  edges = np.linspace(0, top, CURVE_BINS + 1)
  curves = []
  for run in runs:
    step = np.array([int(r['step']) for r in run])
    ret = np.array([float(r['episode_return']) for r in run])
    index = np.clip(np.digitize(step, edges) - 1, 0, CURVE_BINS - 1)
    curve = np.full(CURVE_BINS, np.nan)
    for i in np.unique(index):
      curve[i] = ret[index == i].mean()
    curves.append(curve)
  curves = np.array(curves)
  filled = ~np.all(np.isnan(curves), axis=0)
  return ((edges[1:] + edges[:-1]) / 2)[filled], curves[:, filled]


def steps_label(steps, _position=None):
  """A steps tick as a short label: 0, 250k, 1.5M."""
  if abs(steps) >= 1e6:
    return f'{steps / 1e6:g}M'
  return f'{steps / 1e3:g}k' if steps else '0'


def plot(out, table, path, states=None):
  """Fig. 13's layout: a panel per condition (A–F for the ablations) of the binned episode
  return against steps, mean over seeds and their range, with each seed's gate pass marked."""
  import matplotlib  # pylint: disable=import-outside-toplevel
  matplotlib.use('Agg')
  import matplotlib.pyplot as plt  # pylint: disable=import-outside-toplevel
  import matplotlib.ticker  # pylint: disable=import-outside-toplevel
  states = snapshot(out, table) if states is None else states
  conditions = {}
  for name in table:
    conditions.setdefault(findings.condition_of(name), []).append(name)
  columns = min(3, len(conditions))
  rows = -(-len(conditions) // columns)
  fig, axes = plt.subplots(rows, columns, figsize=(4 * columns, 3 * rows), sharex=True,
                           squeeze=False)
  for ax, (condition, names) in zip(axes.flat, conditions.items()):
    runs = [r for r in (_rows(os.path.join(out, name), 'log.csv') for name in names) if r]
    ax.set_title(f'{condition} ({len(runs)} of {len(names)} seeds)', fontsize=9)
    if not runs:
      continue
    centres, curves = _binned_returns(runs)
    line, = ax.plot(centres, np.nanmean(curves, axis=0), lw=1.2)
    ax.fill_between(centres, np.nanmin(curves, axis=0), np.nanmax(curves, axis=0),
                    color=line.get_color(), alpha=0.25, lw=0)
    passes = [states[name][0]['time_to_gate'] for name in names]
    for gate in (g for g in passes if g):
      ax.axvline(gate['steps'], color='k', ls='--', lw=0.8)
  for ax in axes.flat[len(conditions):]:
    ax.set_visible(False)
  for column in axes.T:  # the lowest panel of each column shown carries the steps axis
    lowest = [ax for ax in column if ax.get_visible()][-1]
    lowest.xaxis.set_tick_params(labelbottom=True)
    lowest.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(steps_label))
    lowest.set_xlabel('environment steps')
  for ax in axes[:, 0]:
    ax.set_ylabel('episode return')
  fig.suptitle('Episode return per condition: mean over seeds, band their range; dashed: a '
               "seed's gate pass", fontsize=9)
  fig.tight_layout()
  fig.savefig(path, dpi=120, format='png')
  plt.close(fig)


def write_summary(out, table, states=None):
  """Writes `summary.md` and `fig13.png` into `out` (from `states`, a `snapshot`, else a new
  one); returns the summary's text."""
  states = snapshot(out, table) if states is None else states
  lines = [f'# Sweep in `{os.path.basename(out)}`', ''] + summary_lines(table, states)
  lines += ['', f'Learning curves: {FIGURE}.', '']
  if findings.applies({findings.condition_of(name) for name in table}):
    lines += findings.findings_lines(table, {name: states[name][0].get('outcome')
                                             for name in table}) + ['']
  text = '\n'.join(lines)
  def write(tmp):
    with open(tmp, 'w') as f:
      f.write(text)
  write_atomically(os.path.join(out, SUMMARY), write)
  write_atomically(os.path.join(out, FIGURE), lambda tmp: plot(out, table, tmp, states))
  return text
