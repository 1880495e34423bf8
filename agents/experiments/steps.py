"""Stepped terrain (§3.4): the largest step height crossed walking and running."""

import os

from agents.experiments import plots
from agents.experiments.trial_runner import Trial, run_trials, success
from agents.records import csv_log
from biped_suite import suite

WALK, RUN = suite.WALK_COMMAND, suite.RUN_COMMAND


def run(policy_path, out, config):
  """§3.4: every step height 0…`step_max_mm` by 1 mm, walking and running; steps.csv,
  steps_summary.csv, steps.png."""
  step_max_mm, distance = config['step_max_mm'], config['distance']
  time_limit, workers = config['time_limit'], config['workers']
  trials = [Trial('stepped_terrain', dict(step_height=mm / 1000, command=w), distance=distance,
                  time_limit=time_limit, label={'gait': g, 'step_height_mm': mm})
            for g, w in (('walk', WALK), ('run', RUN)) for mm in range(step_max_mm + 1)]
  rows = [dict(row, success=success(row))
          for row, _ in run_trials(trials, policy_path, workers, 'steps')]
  csv_log.write(os.path.join(out, 'steps.csv'), rows)
  best = {}
  for g in ('walk', 'run'):
    ok = [r['success'] for r in rows if r['gait'] == g]
    # The largest height with every height up to it crossed; -1: not even flat ground.
    best[g] = next((mm for mm, s in enumerate(ok) if not s), len(ok)) - 1
  plt = plots.pyplot()
  fig, ax = plt.subplots(figsize=(6, 3))
  for g in ('walk', 'run'):
    ax.plot([r['step_height_mm'] for r in rows if r['gait'] == g],
            [r['distance'] for r in rows if r['gait'] == g], 'o-', label=g)
  ax.axhline(distance, color='k', ls=':')
  ax.set_xlabel('step height [mm]')
  ax.set_ylabel('distance covered [m]')
  ax.set_title('§3.4: stepped terrain')
  ax.legend()
  fig.savefig(os.path.join(out, 'steps.png'), dpi=120, bbox_inches='tight')
  plt.close('all')
  summary = [dict(gait=g, largest_step_mm=best[g]) for g in ('walk', 'run')]
  csv_log.write(os.path.join(out, 'steps_summary.csv'), summary)
  plots.print_table(summary, ['gait', 'largest_step_mm'])
  return summary
