"""Learning curves of a training run: `python -m agents.learning_curve --workdir=DIR`.

Plots the episode return against environment steps (each episode a dot, coloured by learning
phase, with a running mean, as Fig. 13 does) and the evaluation distances at ω_v = 0, 1, 2.5
(crosses where the biped fell), from the run's `log.csv` and `eval.csv`. Writes
`learning_curve.png` into the work folder unless --out says otherwise.
"""

import csv
import os

import numpy as np
from absl import app, flags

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


def main(argv):
  del argv
  values = flags.FLAGS
  if not values.workdir:
    raise app.UsageError('--workdir is required')
  print(plot(values.workdir, values.out or os.path.join(values.workdir, 'learning_curve.png'),
             values.window))


if __name__ == '__main__':
  # Defined here, not at import, so that the module can be imported beside agents.train,
  # which owns --workdir in that process.
  flags.DEFINE_string('workdir', None, 'A training work folder.')
  flags.DEFINE_string('out', None, 'PNG path (default: WORKDIR/learning_curve.png).')
  flags.DEFINE_integer('window', 50, 'Episodes in the running mean.')
  app.run(main)
