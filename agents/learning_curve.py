"""Learning curves of a training run: `python -m agents.learning_curve --workdir=DIR`.

Plots the episode return against environment steps (each episode a dot, coloured by learning
phase, with a running mean, as Fig. 13 does) and the evaluation distances at ω_v = 0, 1, 2.5
(crosses where the biped fell), from the run's `log.csv` and `eval.csv`. Writes
`learning_curve.png` into the work folder unless --out says otherwise, and prints the training
episodes by command band per window of steps (`bands`): the share that fell, the mean length
[control steps] and the mean |ẋ| [m/s]. `log.csv`'s ω_v is the command at an episode's end.
"""

import csv
import os

import numpy as np
from absl import app, flags

from agents import command_line

PHASE_COLOURS = {'LP1': 'tab:blue', 'LP2': 'tab:orange', 'LP3': 'tab:green'}


def read(path):
  if not os.path.exists(path):
    raise FileNotFoundError(f'{path} does not exist: is it a training work folder?')
  with open(path) as f:
    return list(csv.DictReader(f))


def plot(workdir, out, window):
  """Draws the two panels from `workdir`'s logs into the PNG `out`."""
  import matplotlib  # pylint: disable=g-import-not-at-top
  matplotlib.use('Agg')
  import matplotlib.pyplot as plt  # pylint: disable=g-import-not-at-top
  episodes = read(os.path.join(workdir, 'log.csv'))
  evals = read(os.path.join(workdir, 'eval.csv'))
  if not episodes:
    raise ValueError(f'{workdir}/log.csv has no episodes yet')
  step = np.array([int(r['step']) for r in episodes])
  ret = np.array([float(r['episode_return']) for r in episodes])
  fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
  for phase, colour in PHASE_COLOURS.items():
    mask = np.array([r['phase'] == phase for r in episodes])
    top.plot(step[mask], ret[mask], '.', ms=2, color=colour, alpha=0.4, label=phase)
  if len(ret) >= window:
    top.plot(step[window - 1:], np.convolve(ret, np.ones(window) / window, 'valid'), 'k-',
             lw=1, label=f'mean of {window}')
  top.set_ylabel('episode return')
  top.legend(fontsize=7, markerscale=4)
  for omega_v in sorted({float(r['omega_v']) for r in evals}):
    rows = [r for r in evals if float(r['omega_v']) == omega_v]
    s = np.array([int(r['step']) for r in rows])
    d = np.array([float(r['distance']) for r in rows])
    fell = np.array([r['fell'] == '1' for r in rows])
    line, = bottom.plot(s, d, '-o', ms=3, label=f'ω_v = {omega_v:g}')
    bottom.plot(s[fell], d[fell], 'x', color=line.get_color(), ms=7)
  bottom.set_xlabel('environment steps')
  bottom.set_ylabel('distance in 10 s [m] (x: fell)')
  bottom.legend(fontsize=7)
  fig.tight_layout()
  fig.savefig(out, dpi=120)
  plt.close(fig)
  return out


def bands(episodes, window, edges):
  """Rows of the table: per `window` steps, per ω_v band [edges[i], edges[i+1]), the
  (share fallen, mean length, mean |ẋ|) of its episodes, or None where it has none; no rows
  without episodes."""
  if window <= 0 or len(edges) < 2 or any(b <= a for a, b in zip(edges, edges[1:])):
    raise ValueError(f'bands need a window > 0 and increasing edges, got {window}, {edges}')
  step = np.array([int(r['step']) for r in episodes])
  omega_v = np.array([float(r['omega_v']) for r in episodes])
  fell = np.array([float(r['fell']) for r in episodes])
  length = np.array([float(r['episode_length']) for r in episodes])
  speed = np.array([float(r['mean_abs_x_dot']) for r in episodes])
  rows = []
  last = int(step.max()) if len(step) else -1
  for start in range(0, last + 1, window):
    in_window = (step >= start) & (step < start + window)
    cells = []
    for low, high in zip(edges, edges[1:]):
      m = in_window & (omega_v >= low) & (omega_v < high)
      cells.append((fell[m].mean(), length[m].mean(), speed[m].mean()) if m.any() else None)
    rows.append((start, cells))
  return rows


def bands_table(rows, edges, window):
  """`bands` as Markdown: one row per window, cells 'share fallen, length, |ẋ|'."""
  head = ' | '.join(f'{a:g}–{b:g}' for a, b in zip(edges, edges[1:]))
  lines = [f'| steps [k] | {head} |', '|---' * len(edges) + '|']
  for start, cells in rows:
    text = ' | '.join('–' if c is None else f'{c[0]:.2f}, {c[1]:.0f}, {c[2]:.1f}' for c in cells)
    lines.append(f'| {start / 1000:g}–{(start + window) / 1000:g} | {text} |')
  return '\n'.join(lines)


def main(argv):
  del argv
  values = flags.FLAGS
  if not values.workdir:
    raise app.UsageError('--workdir is required')
  edges = [float(e) for e in values.bands]
  episodes = read(os.path.join(values.workdir, 'log.csv'))
  print(bands_table(bands(episodes, values.band_window, edges), edges, values.band_window))
  print(plot(values.workdir, values.out or os.path.join(values.workdir, 'learning_curve.png'),
             values.window))


if __name__ == '__main__':
  # Defined here, not at import, so that the module can be imported beside agents.train,
  # which owns --workdir in that process.
  flags.DEFINE_string('workdir', None, 'A training work folder.')
  flags.DEFINE_string('out', None, 'PNG path (default: WORKDIR/learning_curve.png).')
  flags.DEFINE_integer('window', 50, 'Episodes in the running mean.')
  flags.DEFINE_integer('band_window', 500_000, 'Steps per row of the table of command bands.')
  flags.DEFINE_list('bands', ['0', '0.1', '0.5', '1', '1.5', '2', '2.5', '3'],
                    'Edges of the ω_v bands of the table.')
  command_line.run(main, 'agents.learning_curve', (OSError,))
