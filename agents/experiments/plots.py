"""The experiments' shared drawing: matplotlib offscreen, phase shading, energy panels, and the
console table."""

import dataclasses

import numpy as np

from biped_suite import gait

PHASE_COLOURS = {'R': '#f7c6d9', 'L': '#bfe3f5', 'DS': '#b9a6d9', 'F': '#ffffff'}
ENERGY_NAMES = ('kinetic', 'potential', 'elastic', 'total')


def print_table(rows, columns):
  widths = [max(len(c), 9) for c in columns]
  print('  '.join(c.rjust(w) for c, w in zip(columns, widths)))
  for row in rows:
    cells = [f'{row[c]:.3g}' if isinstance(row[c], float) else str(row[c]) for c in columns]
    print('  '.join(cell.rjust(w) for cell, w in zip(cells, widths)))


def pyplot():
  import matplotlib  # pylint: disable=g-import-not-at-top
  matplotlib.use('Agg')
  import matplotlib.pyplot as plt  # pylint: disable=g-import-not-at-top
  return plt


def shade_phases(ax, trace):
  """Shades right/left single stance, DS and F spans as in Fig. 4 and 10."""
  labels = gait.phases(trace.contacts)
  change = np.flatnonzero(labels[1:] != labels[:-1]) + 1
  bounds = np.concatenate([[0], change, [len(labels)]])
  for a, b in zip(bounds, bounds[1:]):
    end = trace.time[min(b, len(labels) - 1)]
    ax.axvspan(trace.time[a], end, color=PHASE_COLOURS[labels[a]], lw=0, alpha=0.8)


def plot_energies(ax, trace, title):
  shade_phases(ax, trace)
  for i, name in enumerate(ENERGY_NAMES):
    e = trace.energies[:, i]
    ax.plot(trace.time, e - e[0] if name != 'elastic' else e, label=name)
  ax.set_xlabel('time [s]')
  ax.set_ylabel('energy change [J] (elastic: absolute)')
  speed = ax.twinx()
  speed.plot(trace.time, trace.x_dot, 'k:', label='ẋ')
  speed.set_ylabel('ẋ [m/s]')
  ax.set_title(title)
  ax.legend(loc='upper left', fontsize=7)


def window(trace, keep):
  return dataclasses.replace(trace, **{f.name: getattr(trace, f.name)[keep]
                                        for f in dataclasses.fields(trace)})
