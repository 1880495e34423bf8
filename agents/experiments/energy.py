"""Energy exchange during walking and running (Fig. 4)."""

import os

from agents.experiments import plots
from agents.experiments.trial_runner import Trial, measure, run_trials
from agents.records import csv_log
from biped_suite import gait, suite

WALK, RUN = suite.WALK_COMMAND, suite.RUN_COMMAND


def run(policy_path, out, config):
  """Fig. 4: energies over `duration` seconds of walking and of running; energy_*.csv,
  energy.png."""
  duration, workers, skip = config['duration'], config['workers'], config['skip']
  trials = [Trial('command', {'omega_v': w}, time_limit=duration,
                  label={'command': g, 'omega_v': w}) for g, w in (('walk', WALK), ('run', RUN))]
  results = run_trials(trials, policy_path, workers, 'energy')
  plt = plots.pyplot()
  fig, axes = plt.subplots(2, 1, figsize=(8, 6))
  rows = []
  for ax, (row, trace) in zip(axes, results):
    window = trace.time >= max(trace.time[-1] - 2.0, trace.time[0])
    labels = gait.phases(trace.contacts)
    csv_log.write(os.path.join(out, f'energy_{row["command"]}.csv'), [
        dict(time=float(t), **{n: float(e) for n, e in zip(plots.ENERGY_NAMES, es)},
             x_dot=float(v), phase=p)
        for t, es, v, p in zip(trace.time, trace.energies, trace.x_dot, labels)])
    plots.plot_energies(ax, plots.window(trace, window), f'Fig. 4: ω_v = {row["omega_v"]} (last 2 s)')
    rows.append(measure(row, trace, skip))
  fig.tight_layout()
  fig.savefig(os.path.join(out, 'energy.png'), dpi=120)
  plt.close('all')
  plots.print_table(rows, ['command', 'omega_v', 'mean_speed', 'gait',
                     'kinetic_potential_correlation', 'fell'])
  return rows
