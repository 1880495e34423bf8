"""The ω_v sweep (Fig. 5, 8): speed, phase ratios and energetics against the command."""

import os

import numpy as np

from agents.experiments import plots
from agents.experiments.trial_runner import ExperimentError, Trial, measure, run_trials
from agents.records import csv_log


def commands(omega_min, omega_max, omega_step):
  """The sweep's ω_v from `omega_min` to `omega_max` (included) by `omega_step`."""
  if not omega_step > 0:
    raise ExperimentError(f'--omega_step must be > 0, got {omega_step}')
  if omega_max < omega_min or omega_min < 0:
    raise ExperimentError(f'the ω_v range [{omega_min}, {omega_max}] is empty or negative')
  return np.round(np.arange(omega_min, omega_max + omega_step / 2, omega_step), 6)


def run(policy_path, out, config):
  """Fig. 5 and 8: one 30 m trial per ω_v of `commands(...)`; sweep.csv, sweep.png,
  energetics.png."""
  omegas = commands(config['omega_min'], config['omega_max'], config['omega_step'])
  distance, time_limit = config['distance'], config['time_limit']
  workers, skip = config['workers'], config['skip']
  trials = [Trial('command', {'omega_v': round(float(w), 6)}, distance=distance,
                  time_limit=time_limit, label={'omega_v': round(float(w), 6)})
            for w in omegas]
  rows = [measure(row, trace, skip)
          for row, trace in run_trials(trials, policy_path, workers, 'sweep')]
  csv_log.write(os.path.join(out, 'sweep.csv'), rows)
  plt = plots.pyplot()
  w = np.array([r['omega_v'] for r in rows])
  fig, ax = plt.subplots(figsize=(7, 4))
  ax.plot(w, [r['mean_speed'] for r in rows], 'o-', ms=3, label='mean speed [m/s]')
  ratio = ax.twinx()
  ratio.plot(w, [r['ds_ratio'] for r in rows], 's', color='purple', ms=3, label='DS ratio')
  ratio.plot(w, [r['f_ratio'] for r in rows], 'd', color='gray', ms=3, label='F ratio')
  ratio.set_ylabel('phase ratio per cycle')
  ax.set_xlabel('ω_v')
  ax.set_ylabel('mean speed [m/s]')
  ax.set_title('Fig. 5: speed and DS / F ratios against ω_v')
  fig.legend(loc='upper left', fontsize=7)
  fig.savefig(os.path.join(out, 'sweep.png'), dpi=120, bbox_inches='tight')
  fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
  colours = {'walk': 'tab:blue', 'transient': 'tab:orange', 'run': 'tab:red', 'none': 'gray'}
  for r in rows:
    for ax, key in zip(axes, ('cost_of_transport', 'variation_of_energy')):
      ax.plot(r['mean_speed'], r[key], 'o', ms=3, color=colours[r['gait']])
  for ax, label in zip(axes, ('CoT (Eq. 8)', 'VoE (Eq. 9)')):
    ax.set_xlabel('mean speed [m/s]')
    ax.set_ylabel(label)
  axes[0].set_title('Fig. 8: blue walk, orange transient, red run')
  fig.savefig(os.path.join(out, 'energetics.png'), dpi=120, bbox_inches='tight')
  plt.close('all')
  plots.print_table(rows[::max(1, len(rows) // 12)],
              ['omega_v', 'mean_speed', 'ds_ratio', 'f_ratio', 'gait', 'cost_of_transport',
               'variation_of_energy', 'fell'])
  return rows
