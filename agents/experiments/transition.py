"""Gait transitions (Fig. 10–12): energies, limit cycles and hip pitch through the ramps."""

import os

import numpy as np

from agents.experiments import plots
from agents.experiments.trial_runner import (TRANSITIONS, final_gait, ramp_starts, ramps,
                                             run_trials, transition_trial)
from agents.records import csv_log
from biped_suite import gait


def run(policy_path, out, config):
  """Fig. 10–12: the three profiles; transition_*.csv, transition_summary.csv, and three
  figures."""
  workers = config['workers']
  trials = [transition_trial(p) for p in TRANSITIONS]
  results = run_trials(trials, policy_path, workers, 'transition')
  plt = plots.pyplot()
  fig, axes = plt.subplots(len(results), 1, figsize=(9, 3 * len(results)))
  theta_fig, theta_ax = plt.subplots(figsize=(8, 3))
  cycle_fig, cycle_axes = plt.subplots(1, len(results), figsize=(4 * len(results), 4))
  rows = []
  for ax, cycle_ax, (row, trace) in zip(axes, cycle_axes, results):
    profile = row['profile']
    # The ramps of the recorded command; one that a fall cut off starts after the trace.
    n_ramps = ramps(profile)
    starts = np.append(ramp_starts(trace), [len(trace)] * n_ramps)[:n_ramps]
    start = int(starts[-1])
    converge = gait.steps_to_converge(trace.contacts, start, TRANSITIONS[profile])
    csv_log.write(os.path.join(out, f'transition_{profile}.csv'), [
        dict(time=float(t), omega_v=float(w), x_dot=float(v), theta=float(th), phase=p,
             thigh_r_x=float(c[0, 0]), thigh_r_z=float(c[0, 1]),
             **{n: float(e) for n, e in zip(plots.ENERGY_NAMES, es)})
        for t, w, v, th, p, c, es in zip(trace.time, trace.omega_v, trace.x_dot, trace.theta,
                                         gait.phases(trace.contacts), trace.thigh_com,
                                         trace.energies)])
    ramp = (f'ramp from {trace.time[starts[0]]:.1f} s' if starts[0] < len(trace)
            else 'fell before the ramp')
    plots.plot_energies(ax, trace, f'Fig. 10: {profile} ({ramp})')
    theta_ax.plot(trace.time, trace.theta, label=profile)
    before = np.arange(len(trace)) < starts[0]
    cycle_ax.plot(trace.thigh_com[before, 0, 0], trace.thigh_com[before, 0, 1], lw=0.8,
                  label='before')
    cycle_ax.plot(trace.thigh_com[~before, 0, 0], trace.thigh_com[~before, 0, 1], lw=0.8,
                  label='after')
    cycle_ax.set_title(f'Fig. 11: {profile}')
    cycle_ax.set_xlabel('x [m]')
    cycle_ax.set_ylabel('z [m]')
    cycle_ax.legend(fontsize=7)
    final_class, final = final_gait(trace)
    rows.append(dict(row, steps_to_converge=-1 if converge is None else converge,
                     final_gait=final_class,
                     final_speed=gait.mean_speed(trace.x[final], trace.time[final])))
  theta_ax.set_xlabel('time [s]')
  theta_ax.set_ylabel('θ [rad]')
  theta_ax.set_title('Fig. 12: hip pitch during transitions')
  theta_ax.legend(fontsize=7)
  fig.tight_layout()
  fig.savefig(os.path.join(out, 'transition.png'), dpi=110)
  theta_fig.savefig(os.path.join(out, 'theta.png'), dpi=120, bbox_inches='tight')
  cycle_fig.savefig(os.path.join(out, 'limit_cycles.png'), dpi=120, bbox_inches='tight')
  plt.close('all')
  csv_log.write(os.path.join(out, 'transition_summary.csv'), rows)
  plots.print_table(rows, ['profile', 'distance', 'fell', 'steps_to_converge', 'final_gait',
                     'final_speed'])
  return rows
