r"""The paper's §3 experiments, viewer-free, from a policy file.

    python -m agents.rollout --experiment=sweep --policy=agents/pretrained/policy.safetensors \
        --out=results/sweep
    python -m agents.rollout --experiment=report --policy=zero --out=/tmp/report

Experiments: sweep (Fig. 5, 8), energy (Fig. 4), noise (Fig. 6, Table 3), steps (§3.4),
transition (Fig. 10–12), video, report (all of them and a Markdown summary beside the paper's
values). `--policy` also takes the built-ins `zero` and `random`. Each prints a short table and
writes CSV and PNG files into `--out`; files appear only when the experiment completes.
Each experiment is a module of `agents.experiments`; this binary gives them flags and staging.
"""

import os

from absl import flags

from agents import command_line, policy as policy_lib
from agents.experiments import (command_sweep, energy, noise_robustness, report, steps,
                                transition, video)
from agents.experiments.trial_runner import ExperimentError, staged

MODULES = {'sweep': command_sweep, 'energy': energy, 'noise': noise_robustness, 'steps': steps,
           'transition': transition, 'video': video, 'report': report}
EXPERIMENTS = tuple(MODULES)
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


def run(config):
  """Validates `config` (see `defaults`), then runs the experiment into a staged folder."""
  name, policy_path, out = config['experiment'], config['policy'], config['out']
  if name not in EXPERIMENTS:
    raise ExperimentError(f'unknown experiment {name!r}; valid: {EXPERIMENTS}')
  if not policy_path or not out:
    raise ExperimentError('--policy and --out are required')
  policy_lib.load(policy_path)  # raises PolicyFileError before anything is written
  if name in ('sweep', 'report'):
    command_sweep.commands(config['omega_min'], config['omega_max'], config['omega_step'])
  if config['workers'] < 1:
    raise ExperimentError(f'--workers must be >= 1, got {config["workers"]}')
  with staged(out) as stage:
    result = MODULES[name].run(policy_path, stage, config)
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
    raise ExperimentError(f'unknown settings {sorted(unknown)}; valid: {sorted(config)}')
  config.update(overrides)
  return config


if __name__ == '__main__':
  command_line.run(main, 'agents.rollout', (ExperimentError, policy_lib.PolicyFileError))
