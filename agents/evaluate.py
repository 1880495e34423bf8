r"""The gate on one policy file: a pass/fail table with reasons; exit status 0 only on a pass.

    python -m agents.evaluate --policy=agents/pretrained/policy.safetensors
    python -m agents.evaluate --policy=runs/seed0/best.safetensors --stages=steady

The criteria are `agents.experiments.gate`'s (README, *The gate*).
"""

import sys

from absl import app, flags

from agents.experiments import gate

_POLICY = flags.DEFINE_string('policy', None, 'A policy file (.safetensors with its sidecar).')
_WORKERS = flags.DEFINE_integer('workers', 2, 'Processes that run the trials.')
_STAGES = flags.DEFINE_list('stages', list(gate.STAGES), f'Stages to run, of {gate.STAGES}.')
_STOP_EARLY = flags.DEFINE_bool('stop_early', False, 'Stop at the first stage that fails.')


def main(argv):
  del argv
  if not _POLICY.value:
    raise app.UsageError('--policy is required')
  if _WORKERS.value < 1:
    raise app.UsageError(f'--workers must be >= 1, got {_WORKERS.value}')
  unknown = sorted(set(_STAGES.value) - set(gate.STAGES))
  if unknown or not _STAGES.value:
    raise app.UsageError(f'--stages must name some of {gate.STAGES}, got {_STAGES.value}')
  checks, passed = gate.evaluate(_POLICY.value, _WORKERS.value, _STAGES.value,
                                 _STOP_EARLY.value)
  print(gate.table(checks))
  print(f'\n{"PASS" if passed else "FAIL"}: {sum(c.passed for c in checks)} of {len(checks)} '
        'checks passed')
  sys.exit(0 if passed else 1)


if __name__ == '__main__':
  app.run(main)
