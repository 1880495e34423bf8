r"""The gate on one policy file: a pass/fail table with reasons; exit status 0 only on a pass.

    python -m agents.evaluate --policy=agents/pretrained/policy.safetensors
    python -m agents.evaluate --policy=runs/seed0/best.safetensors --stages=steady

The criteria are `agents.experiments.gate`'s (README, *The gate*).
"""

import sys

from absl import app, flags

from agents.experiments import gate

def define_flags():
  """The binary's flags; defined when it runs, not at import, beside agents.rollout's (which
  has --policy and --workers too) in one process."""
  flags.DEFINE_string('policy', None, 'A policy file (.safetensors with its sidecar).')
  flags.DEFINE_integer('workers', 2, 'Processes that run the trials.')
  flags.DEFINE_list('stages', list(gate.STAGES), f'Stages to run, of {gate.STAGES}.')
  flags.DEFINE_bool('stop_early', False, 'Stop at the first stage that fails.')


def main(argv):
  del argv
  values = flags.FLAGS
  if not values.policy:
    raise app.UsageError('--policy is required')
  if values.workers < 1:
    raise app.UsageError(f'--workers must be >= 1, got {values.workers}')
  unknown = sorted(set(values.stages) - set(gate.STAGES))
  if unknown or not values.stages:
    raise app.UsageError(f'--stages must name some of {gate.STAGES}, got {values.stages}')
  checks, passed = gate.evaluate(values.policy, values.workers, values.stages,
                                 values.stop_early)
  print(gate.table(checks))
  print(f'\n{"PASS" if passed else "FAIL"}: {sum(c.passed for c in checks)} of {len(checks)} '
        'checks passed')
  sys.exit(0 if passed else 1)


if __name__ == '__main__':
  define_flags()
  app.run(main)
