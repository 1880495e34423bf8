r"""The gate on one policy file: a pass/fail table with reasons; exit status 0 only on a pass.

    python -m agents.evaluate --policy=agents/pretrained/policy.safetensors
    python -m agents.evaluate --policy=runs/seed0/best.safetensors --screen

The criteria are `agents.experiments.gate`'s (README, *The gate*).
"""

import sys

from absl import app, flags

from agents.experiments import gate

_POLICY = flags.DEFINE_string('policy', None, 'A policy file (.safetensors with its sidecar).')
_WORKERS = flags.DEFINE_integer('workers', 2, 'Processes that run the trials.')
_SCREEN = flags.DEFINE_bool('screen', False, 'Only the cheap screen (walk and run).')


def main(argv):
  del argv
  if not _POLICY.value:
    raise app.UsageError('--policy is required')
  if _WORKERS.value < 1:
    raise app.UsageError(f'--workers must be >= 1, got {_WORKERS.value}')
  checks, passed = gate.evaluate(_POLICY.value, _WORKERS.value, _SCREEN.value)
  print(gate.table(checks))
  print(f'\n{"PASS" if passed else "FAIL"}: {sum(c.passed for c in checks)} of {len(checks)} '
        'checks passed')
  sys.exit(0 if passed else 1)


if __name__ == '__main__':
  app.run(main)
