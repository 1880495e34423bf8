r"""The paper's §3 experiments, viewer-free, from a policy file.

    python -m agents.rollout --experiment=sweep --policy=agents/pretrained/policy.safetensors \
        --out=results/sweep
    python -m agents.rollout --experiment=report --policy=zero --out=/tmp/report

Experiments: sweep (Fig. 5, 8), energy (Fig. 4), noise (Fig. 6, Table 3), steps (§3.4),
transition (Fig. 10–12), video, report (all of them and a Markdown summary beside the paper's
values). `--policy` also takes the built-ins `zero` and `random`. Each prints a short table and
writes CSV and PNG files into `--out`; files appear only when the experiment completes.
"""

import dataclasses
import importlib.metadata
import os

import numpy as np
from absl import app, flags

from agents import csvfile, policy as policy_lib
from agents.experiments.trials import (TRANSITIONS, Trial, environment_options, final_gait,
                                       last_ramp_start, measure, run_trials, staged,
                                       transition_trial)
from biped_suite import flatten, gait, noise, suite

EXPERIMENTS = ('sweep', 'energy', 'noise', 'steps', 'transition', 'video', 'report')
FLAGS = flags.FLAGS
flags.DEFINE_enum('experiment', None, EXPERIMENTS, 'Which experiment to run.')
flags.DEFINE_string('policy', None, "A policy file, or 'zero' / 'random'.")
flags.DEFINE_string('out', None, 'Output folder (created; existing files of the same name are '
                    'replaced).')
flags.DEFINE_float('omega_min', 0.0, 'Sweep: first ω_v.')
flags.DEFINE_float('omega_max', 2.93, 'Sweep: last ω_v (included).')
flags.DEFINE_float('omega_step', 0.01, 'Sweep: ω_v spacing.')
flags.DEFINE_float('distance', 30.0, 'Sweep, steps: trial length [m].')
flags.DEFINE_float('time_limit', 90.0, 'Longest trial [s] (a slow policy stops here).')
flags.DEFINE_integer('trials', 10, 'Noise: trials per observation group and gait.')
flags.DEFINE_integer('step_max_mm', 20, 'Steps: largest step height tried [mm].')
flags.DEFINE_float('duration', 10.0, 'Energy, video: seconds simulated.')
flags.DEFINE_float('skip', 2.0, 'Seconds at the start of each trial left out of gait measures.')
flags.DEFINE_enum('scenario', 'walk', ['walk', 'run', 'walk_to_run', 'run_to_walk',
                                       'walk_run_walk'], 'Video: what to film.')
flags.DEFINE_integer('workers', 2, 'Processes for the many-trial experiments.')

WALK, RUN = suite.WALK_COMMAND, suite.RUN_COMMAND
NOISE_GOAL = {'walk': 10.0, 'run': 20.0}  # metres after the noise starts (§3.1)
PHASE_COLOURS = {'R': '#f7c6d9', 'L': '#bfe3f5', 'DS': '#b9a6d9', 'F': '#ffffff'}
ENERGY_NAMES = ('kinetic', 'potential', 'elastic', 'total')
SOFTWARE = ('mujoco', 'dm-control', 'dm-env', 'numpy', 'torch')  # named in the report
PAPER = {  # values the paper reports, for the report's comparison table
    'speed range [m/s]': '0.51–3.02',
    'walking speed at ω_v = 0 [m/s]': '≈0.51 (walk for ω_v ≤ 0.1)',
    'Froude range (ẋ/√(gl))': '0.18–1.08',
    'largest step, walking [cm]': '1.0',
    'largest step, running [cm]': '0.8',
    'walk→run steps to converge': '< 2',
    'run→walk steps to converge': '≈ 4',
}


class RolloutError(ValueError):
  """Bad input to an experiment: nothing is written."""


def print_table(rows, columns):
  widths = [max(len(c), 9) for c in columns]
  print('  '.join(c.rjust(w) for c, w in zip(columns, widths)))
  for row in rows:
    cells = [f'{row[c]:.3g}' if isinstance(row[c], float) else str(row[c]) for c in columns]
    print('  '.join(cell.rjust(w) for cell, w in zip(cells, widths)))


def _pyplot():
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


# --- experiments -------------------------------------------------------------------------------


def sweep(policy_path, out, omegas, distance, time_limit, workers, skip):
  trials = [Trial('command', {'omega_v': round(float(w), 6)}, distance=distance,
                  time_limit=time_limit, label={'omega_v': round(float(w), 6)})
            for w in omegas]
  rows = [measure(row, trace, skip)
          for row, trace in run_trials(trials, policy_path, workers, 'sweep')]
  csvfile.write(os.path.join(out, 'sweep.csv'), rows)
  plt = _pyplot()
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
  print_table(rows[::max(1, len(rows) // 12)],
              ['omega_v', 'mean_speed', 'ds_ratio', 'f_ratio', 'gait', 'cost_of_transport',
               'variation_of_energy', 'fell'])
  return rows


def energy(policy_path, out, duration, workers, skip):
  trials = [Trial('command', {'omega_v': w}, time_limit=duration,
                  label={'command': g, 'omega_v': w}) for g, w in (('walk', WALK), ('run', RUN))]
  results = run_trials(trials, policy_path, workers, 'energy')
  plt = _pyplot()
  fig, axes = plt.subplots(2, 1, figsize=(8, 6))
  rows = []
  for ax, (row, trace) in zip(axes, results):
    window = trace.time >= max(trace.time[-1] - 2.0, trace.time[0])
    labels = gait.phases(trace.contacts)
    csvfile.write(os.path.join(out, f'energy_{row["command"]}.csv'), [
        dict(time=float(t), **{n: float(e) for n, e in zip(ENERGY_NAMES, es)},
             x_dot=float(v), phase=p)
        for t, es, v, p in zip(trace.time, trace.energies, trace.x_dot, labels)])
    plot_energies(ax, _window(trace, window), f'Fig. 4: ω_v = {row["omega_v"]} (last 2 s)')
    rows.append(measure(row, trace, skip))
  fig.tight_layout()
  fig.savefig(os.path.join(out, 'energy.png'), dpi=120)
  plt.close('all')
  print_table(rows, ['command', 'omega_v', 'mean_speed', 'gait',
                     'kinetic_potential_correlation', 'fell'])
  return rows


def _window(trace, keep):
  return dataclasses.replace(trace, **{f.name: getattr(trace, f.name)[keep]
                                        for f in dataclasses.fields(trace)})


def noise_robustness(policy_path, out, trials_per_case, time_limit, workers):
  start = suite.NOISE_START
  trials = []
  for g in ('walk', 'run'):
    for group in noise.GROUPS:
      for seed in range(trials_per_case):
        trials.append(Trial('noise_injection', dict(observation=group, gait=g, start=start),
                            distance=NOISE_GOAL[g], goal_from=start, time_limit=time_limit,
                            seed=seed, label={'gait': g, 'observation': group, 'seed': seed}))
  per_trial = [dict(row, success=int(row['reached'] and not row['fell']))
               for row, _ in run_trials(trials, policy_path, workers, 'noise')]
  csvfile.write(os.path.join(out, 'noise_trials.csv'), per_trial)
  rows = []
  for g in ('walk', 'run'):
    for group in noise.GROUPS:
      cases = [r for r in per_trial if r['gait'] == g and r['observation'] == group]
      rows.append(dict(gait=g, observation=group, sigma=noise.SIGMA[g][group],
                       trials=len(cases), successes=sum(r['success'] for r in cases),
                       rate=float(np.mean([r['success'] for r in cases]))))
  csvfile.write(os.path.join(out, 'noise.csv'), rows)
  plt = _pyplot()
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
  print_table(rows, ['gait', 'observation', 'sigma', 'successes', 'trials'])
  return rows


def step_heights(policy_path, out, step_max_mm, distance, time_limit, workers):
  trials = [Trial('stepped_terrain', dict(step_height=mm / 1000, command=w), distance=distance,
                  time_limit=time_limit, label={'gait': g, 'step_height_mm': mm})
            for g, w in (('walk', WALK), ('run', RUN)) for mm in range(step_max_mm + 1)]
  rows = [dict(row, success=int(row['reached'] and not row['fell']))
          for row, _ in run_trials(trials, policy_path, workers, 'steps')]
  csvfile.write(os.path.join(out, 'steps.csv'), rows)
  best = {}
  for g in ('walk', 'run'):
    ok = [r['success'] for r in rows if r['gait'] == g]
    # The largest height with every height up to it crossed; -1: not even flat ground.
    best[g] = next((mm for mm, s in enumerate(ok) if not s), len(ok)) - 1
  plt = _pyplot()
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
  csvfile.write(os.path.join(out, 'steps_summary.csv'), summary)
  print_table(summary, ['gait', 'largest_step_mm'])
  return summary


def transitions(policy_path, out, workers, skip):
  ramp = suite.RAMP_START
  trials = [transition_trial(p) for p in TRANSITIONS]
  results = run_trials(trials, policy_path, workers, 'transition')
  plt = _pyplot()
  fig, axes = plt.subplots(len(results), 1, figsize=(9, 3 * len(results)))
  theta_fig, theta_ax = plt.subplots(figsize=(8, 3))
  cycle_fig, cycle_axes = plt.subplots(1, len(results), figsize=(4 * len(results), 4))
  rows = []
  for ax, cycle_ax, (row, trace) in zip(axes, cycle_axes, results):
    profile = row['profile']
    start = int(np.searchsorted(trace.time, last_ramp_start(profile)))
    converge = gait.steps_to_converge(trace.contacts, start, TRANSITIONS[profile])
    csvfile.write(os.path.join(out, f'transition_{profile}.csv'), [
        dict(time=float(t), omega_v=float(w), x_dot=float(v), theta=float(th), phase=p,
             thigh_r_x=float(c[0, 0]), thigh_r_z=float(c[0, 1]),
             **{n: float(e) for n, e in zip(ENERGY_NAMES, es)})
        for t, w, v, th, p, c, es in zip(trace.time, trace.omega_v, trace.x_dot, trace.theta,
                                         gait.phases(trace.contacts), trace.thigh_com,
                                         trace.energies)])
    plot_energies(ax, trace, f'Fig. 10: {profile} (ramp from {ramp} s)')
    theta_ax.plot(trace.time, trace.theta, label=profile)
    before = trace.time < ramp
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
  csvfile.write(os.path.join(out, 'transition_summary.csv'), rows)
  print_table(rows, ['profile', 'distance', 'fell', 'steps_to_converge', 'final_gait',
                     'final_speed'])
  return rows


def video(policy_path, out, scenario, duration, fps=25, size=(240, 320)):
  """A GIF of `scenario` from the side camera, rendered offscreen (MUJOCO_GL=egl or osmesa)."""
  plt = _pyplot()
  from matplotlib import animation  # pylint: disable=g-import-not-at-top
  if scenario in TRANSITIONS:
    task, kwargs = 'transition', {'profile': scenario}
  else:
    task, kwargs = 'command', {'omega_v': WALK if scenario == 'walk' else RUN}
  act = policy_lib.load(policy_path)
  env = suite.load('passive_biped', task, task_kwargs={**environment_options(act), **kwargs},
                   environment_kwargs={'time_limit': duration})
  every = max(1, round(1 / (fps * env.control_timestep())))
  frames = []
  time_step, steps = env.reset(), 0
  while not time_step.last():
    if steps % every == 0:
      frames.append(env.physics.render(*size, camera_id='passive_biped/side'))
    time_step = env.step(act(flatten(time_step.observation)))
    steps += 1
  fig = plt.figure(figsize=(size[1] / 100, size[0] / 100), dpi=100)
  image = fig.figimage(frames[0])
  writer = animation.PillowWriter(fps=fps)
  path = os.path.join(out, f'{scenario}.gif')
  with writer.saving(fig, path, dpi=100):
    for frame in frames:
      image.set_data(frame)
      writer.grab_frame()
  plt.close('all')
  print(f'{len(frames)} frames of {scenario}: {os.path.basename(path)}')
  return os.path.basename(path)


def report(policy_path, out, config):
  """Every experiment into `out` and `summary.md` with each figure beside the paper's."""
  results = {}
  for name in ('sweep', 'energy', 'noise', 'steps', 'transition'):
    folder = os.path.join(out, name)
    os.makedirs(folder)
    print(f'## {name}')
    results[name] = run_experiment(name, policy_path, folder, config)
  moving = [r for r in results['sweep'] if not r['fell'] and r['mean_speed'] > 0.05]
  speeds = [r['mean_speed'] for r in moving]
  walk_row = min(results['sweep'], key=lambda r: abs(r['omega_v'] - WALK))
  transition = {r['profile']: r for r in results['transition']}
  steps = {r['gait']: r['largest_step_mm'] for r in results['steps']}
  ours = {
      'speed range [m/s]': f'{min(speeds):.2f}–{max(speeds):.2f}' if speeds else 'no gait',
      'walking speed at ω_v = 0 [m/s]': (f'{walk_row["mean_speed"]:.2f} at ω_v = '
                                         f'{walk_row["omega_v"]:g} ({walk_row["gait"]}, '
                                         f'fell={bool(walk_row["fell"])})'),
      'Froude range (ẋ/√(gl))': (f'{gait.froude(min(speeds)):.2f}–{gait.froude(max(speeds)):.2f}'
                                 if speeds else '–'),
      'largest step, walking [cm]': _step_text(steps['walk']),
      'largest step, running [cm]': _step_text(steps['run']),
      'walk→run steps to converge': _steps_text(transition['walk_to_run']),
      'run→walk steps to converge': _steps_text(transition['run_to_walk']),
  }
  lines = [f'# Report for `{policy_path}`', '',
           f'Generated by `python -m agents.rollout --experiment=report --policy={policy_path}`.',
           '', software_line(software_versions()), '', '| measure | this policy | paper |', '|---|---|---|']
  lines += [f'| {k} | {ours[k]} | {PAPER[k]} |' for k in PAPER]
  lines += ['', '## Noise robustness (Fig. 6): successes of trials', '',
            '| observation | walk | run |', '|---|---|---|']
  for group in noise.GROUPS:
    cells = [f'{r["successes"]}/{r["trials"]}' for g in ('walk', 'run')
             for r in results['noise'] if r['gait'] == g and r['observation'] == group]
    lines.append(f'| {group} | {cells[0]} | {cells[1]} |')
  lines += ['', '## Gait classes over the sweep (Fig. 5)', '']
  for name in gait.GAITS:
    w = [r['omega_v'] for r in results['sweep'] if r['gait'] == name]
    if w:
      lines.append(f'- {name}: {len(w)} commands, ω_v from {min(w):g} to {max(w):g}')
  lines += ['', 'Figures: sweep/sweep.png, sweep/energetics.png, energy/energy.png, '
            'noise/noise.png, steps/steps.png, transition/transition.png, '
            'transition/limit_cycles.png, transition/theta.png.', '']
  with open(os.path.join(out, 'summary.md'), 'w') as f:
    f.write('\n'.join(lines))
  print('\n'.join(lines[6:6 + len(PAPER) + 2]))
  return ours


def software_versions():
  """{package: installed version} of the packages a report's numbers depend on."""
  return {name: importlib.metadata.version(name) for name in SOFTWARE}


def software_line(versions):
  """The report's line naming the versions it ran on."""
  return 'Run on ' + ', '.join(f'{name} {version}' for name, version in versions.items()) + '.'


def _step_text(mm):
  return 'none (fails on flat ground)' if mm < 0 else f'{mm / 10:.1f}'


def _steps_text(row):
  if row['fell']:
    return 'fell'
  return 'not settled' if row['steps_to_converge'] < 0 else str(row['steps_to_converge'])


def sweep_commands(omega_min, omega_max, omega_step):
  if not omega_step > 0:
    raise RolloutError(f'--omega_step must be > 0, got {omega_step}')
  if omega_max < omega_min or omega_min < 0:
    raise RolloutError(f'the ω_v range [{omega_min}, {omega_max}] is empty or negative')
  return np.round(np.arange(omega_min, omega_max + omega_step / 2, omega_step), 6)


def run_experiment(name, policy_path, out, config):
  """Runs experiment `name` into the existing folder `out`; `config` holds the flag values."""
  if name == 'sweep':
    commands = sweep_commands(config['omega_min'], config['omega_max'], config['omega_step'])
    return sweep(policy_path, out, commands, config['distance'], config['time_limit'],
                 config['workers'], config['skip'])
  if name == 'energy':
    return energy(policy_path, out, config['duration'], config['workers'], config['skip'])
  if name == 'noise':
    return noise_robustness(policy_path, out, config['trials'], config['time_limit'],
                            config['workers'])
  if name == 'steps':
    return step_heights(policy_path, out, config['step_max_mm'], config['distance'],
                        config['time_limit'], config['workers'])
  if name == 'transition':
    return transitions(policy_path, out, config['workers'], config['skip'])
  if name == 'video':
    return video(policy_path, out, config['scenario'], config['duration'])
  if name == 'report':
    return report(policy_path, out, config)
  raise RolloutError(f'unknown experiment {name!r}; valid: {EXPERIMENTS}')


def run(config):
  """Validates `config` (see `defaults`), then runs the experiment into a staged folder."""
  name, policy_path, out = config['experiment'], config['policy'], config['out']
  if name not in EXPERIMENTS:
    raise RolloutError(f'unknown experiment {name!r}; valid: {EXPERIMENTS}')
  if not policy_path or not out:
    raise RolloutError('--policy and --out are required')
  policy_lib.load(policy_path)  # raises PolicyFileError before anything is written
  if name in ('sweep', 'report'):
    sweep_commands(config['omega_min'], config['omega_max'], config['omega_step'])
  if config['workers'] < 1:
    raise RolloutError(f'--workers must be >= 1, got {config["workers"]}')
  with staged(out) as stage:
    result = run_experiment(name, policy_path, stage, config)
  print(f'{name}: written to {os.path.abspath(out)}')
  return result


def main(argv):
  del argv
  run({name: FLAGS[name].value for name in _CONFIG_FLAGS})


_CONFIG_FLAGS = ('experiment', 'policy', 'out', 'omega_min', 'omega_max', 'omega_step',
                 'distance', 'time_limit', 'trials', 'step_max_mm', 'duration', 'skip',
                 'scenario', 'workers')


def defaults(**overrides):
  """The flags' default configuration with `overrides`, for calling `main` from Python."""
  config = {name: FLAGS[name].default for name in _CONFIG_FLAGS}
  unknown = set(overrides) - set(config)
  if unknown:
    raise RolloutError(f'unknown settings {sorted(unknown)}; valid: {sorted(config)}')
  config.update(overrides)
  return config


if __name__ == '__main__':
  app.run(main)
