r"""The gate on one policy file, or on an actor of a training checkpoint: a pass/fail table with
reasons; exit status 0 only on a pass.

    python -m agents.evaluate --policy=agents/pretrained/policy.safetensors
    python -m agents.evaluate --policy=runs/seed0/best.safetensors --stages=steady
    python -m agents.evaluate --checkpoint=runs/seed0/checkpoint.pt --actor=learner

The criteria are `agents.experiments.gate`'s (README, *Evaluating a policy: the gate*). A
checkpoint holds the learner's actor and, in a run with --actor_average_rate, the average of
its weights that training evaluates, gates and saves: `--actor` picks one.
"""

import sys

from absl import app, flags

from agents import command_line, policy
from agents.experiments import gate
from agents.records import checkpoint


def define_flags():
  """The binary's flags; defined when it runs, not at import, beside agents.rollout's (which
  has --policy and --workers too) in one process."""
  flags.DEFINE_string('policy', None, 'A policy file (.safetensors with its sidecar).')
  flags.DEFINE_string('checkpoint', None, 'A training checkpoint (WORKDIR/checkpoint.pt), '
                      'instead of --policy.')
  flags.DEFINE_enum('actor', 'evaluated', policy.CHECKPOINT_ACTORS,
                    'Of a --checkpoint: the actor that training evaluates and gates (the '
                    "average with --actor_average_rate, else the learner's), or the learner's "
                    'own.')
  flags.DEFINE_integer('workers', 2, 'Processes that run the trials.')
  flags.DEFINE_list('stages', list(gate.STAGES), f'Stages to run, of {gate.STAGES}.')
  flags.DEFINE_bool('stop_early', False, 'Stop at the first stage that fails.')


def main(argv):
  del argv
  values = flags.FLAGS
  if bool(values.policy) == bool(values.checkpoint):
    raise app.UsageError('pass one of --policy and --checkpoint')
  if values.policy and values['actor'].present:
    raise app.UsageError('--actor picks an actor of a --checkpoint; a policy file holds one')
  if values.workers < 1:
    raise app.UsageError(f'--workers must be >= 1, got {values.workers}')
  unknown = sorted(set(values.stages) - set(gate.STAGES))
  if unknown or not values.stages:
    raise app.UsageError(f'--stages must name some of {gate.STAGES}, got {values.stages}')
  if values.policy:
    checks, passed = gate.evaluate(values.policy, values.workers, values.stages,
                                   values.stop_early)
  else:
    actor, config, step = policy.checkpoint_actor(values.checkpoint, values.actor)
    print(f'{values.checkpoint}: the {values.actor} actor at step {step}')
    checks, passed = gate.evaluate_actor(actor, config, values.workers, values.stages,
                                         values.stop_early)
  print(gate.table(checks))
  print(f'\n{"PASS" if passed else "FAIL"}: {sum(c.passed for c in checks)} of {len(checks)} '
        'checks passed')
  sys.exit(0 if passed else 1)


if __name__ == '__main__':
  define_flags()
  command_line.run(main, 'agents.evaluate',
                   (policy.PolicyFileError, checkpoint.CheckpointError))
