"""Robustness to observation noise (Fig. 6, Table 3)."""

import os

import numpy as np

from agents.experiments import plots
from agents.experiments.trial_runner import Trial, run_trials, success
from agents.records import csv_log
from biped_suite import noise, suite

NOISE_GOAL = {'walk': 10.0, 'run': 20.0}  # metres after the noise starts (§3.1)


def run(policy_path, out, config):
  """Fig. 6, Table 3: `trials` seeds per observation group and gait; noise_trials.csv,
  noise.csv, noise.png."""
  trials_per_case, time_limit, workers = config['trials'], config['time_limit'], config['workers']
  start = suite.NOISE_START
  trials = []
  for g in ('walk', 'run'):
    for group in noise.GROUPS:
      for seed in range(trials_per_case):
        trials.append(Trial('noise_injection', dict(observation=group, gait=g, start=start),
                            distance=NOISE_GOAL[g], goal_from=start, time_limit=time_limit,
                            seed=seed, label={'gait': g, 'observation': group, 'seed': seed}))
  per_trial = [dict(row, success=success(row))
               for row, _ in run_trials(trials, policy_path, workers, 'noise')]
  csv_log.write(os.path.join(out, 'noise_trials.csv'), per_trial)
  rows = []
  for g in ('walk', 'run'):
    for group in noise.GROUPS:
      cases = [r for r in per_trial if r['gait'] == g and r['observation'] == group]
      rows.append(dict(gait=g, observation=group, sigma=noise.SIGMA[g][group],
                       trials=len(cases), successes=sum(r['success'] for r in cases),
                       rate=float(np.mean([r['success'] for r in cases]))))
  csv_log.write(os.path.join(out, 'noise.csv'), rows)
  plt = plots.pyplot()
  fig, ax = plt.subplots(figsize=(8, 3.5))
  names = list(noise.GROUPS)
  for k, g in enumerate(('walk', 'run')):
    ax.bar(np.arange(len(names)) + 0.4 * k, [r['rate'] for r in rows if r['gait'] == g],
           width=0.4, label=g)
  ax.set_xticks(np.arange(len(names)) + 0.2, names)
  ax.set_ylabel('success rate')
  ax.set_title(f'Fig. 6: gait kept under Table 3 noise ({trials_per_case} trials each)')
  ax.legend()
  fig.savefig(os.path.join(out, 'noise.png'), dpi=120, bbox_inches='tight')
  plt.close('all')
  plots.print_table(rows, ['gait', 'observation', 'sigma', 'successes', 'trials'])
  return rows
