r"""Studies of many training runs on Ray: seeds, screens of the time to the gate, the Fig. 13
ablations, body variants.

    python -m agents.sweep --sweep=ablations --out=runs/fig13 --steps=300000 --seeds=0
    python -m agents.sweep --sweep=seeds --out=runs/seeds --address=auto   # on a Ray cluster
    python -m agents.sweep --sweep=ablations --out=runs/fig13 --summarise  # refresh the tables

A sweep is a table of conditions, each a few `agents.train` flags (SWEEPS); a trial is one
condition at one seed, run as the training binary itself (`python -m agents.train --resume`)
in its own folder `OUT/<condition>-seed<k>/`, with the same checkpoints, gate and
`best.safetensors`. Ray schedules the trials, as many at once as the CPUs allow
(`--cpus_per_trial` each), and retries a trial whose process dies; it then resumes from its
last checkpoint. A finished trial leaves `result.json`; running the same command again runs
only the unfinished trials. `OUT` is plain storage: local, or shared (NFS) on a cluster.
Results: `OUT/summary.md` and `OUT/fig13.png` (`agents.sweeps.summary`), refreshed as trials
finish and every 10 minutes.
"""

import os
import sys
import time

from absl import app, flags

from agents import command_line
from agents.sweeps import summary
from agents.sweeps.ray_sweep import SWEEPS, SweepFailed, SweepSettingsError, run_sweep, trials


def define_flags():
  """The binary's flags; defined when it runs, not at import, beside agents.train's and
  agents.rollout's in one process."""
  flags.DEFINE_enum('sweep', None, list(SWEEPS), 'Which sweep to run.')
  flags.DEFINE_string('out', None, 'Storage folder of the sweep (shared on a cluster).')
  flags.DEFINE_integer('steps', None, "Environment steps per trial (default: train's); a "
                       'condition with its own total_steps keeps it.')
  flags.DEFINE_list('seeds', ['0', '1', '2'], 'Seeds of every condition.')
  flags.DEFINE_string('address', None, "A Ray cluster ('auto' or HOST:PORT); without it, a "
                      'local Ray instance on this machine.')
  flags.DEFINE_float('cpus_per_trial', 2, 'CPUs Ray reserves for one trial (a training uses '
                     'two: the trainer and its actor worker).')
  flags.DEFINE_integer('retries', 3, 'Times Ray restarts a trial whose process dies.')
  flags.DEFINE_list('train_flags', [], 'Extra agents.train flags for every trial, e.g. '
                    'eval_every=100000.')
  flags.DEFINE_bool('summarise', False, 'Only rewrite summary.md and fig13.png.')


def _parse_train_flags(items):
  """{name: value} from 'name=value' items."""
  parsed = {}
  for item in items:
    name, sep, value = item.partition('=')
    if not sep or not name:
      raise app.UsageError(f'--train_flags takes name=value items, got {item!r}')
    parsed[name.lstrip('-')] = value
  return parsed


def main(argv):
  del argv
  values = flags.FLAGS
  if not values.sweep or not values.out:
    raise app.UsageError('--sweep and --out are required')
  try:
    seeds = [int(s) for s in values.seeds]
  except ValueError as e:
    raise app.UsageError(f'--seeds takes integers, got {values.seeds}') from e
  extra = _parse_train_flags(values.train_flags)
  table = trials(values.sweep, seeds, values.steps, extra)
  if values.summarise:
    print(summary.write_summary(os.path.abspath(values.out), table))
    return
  start = time.time()
  try:
    run_sweep(values.sweep, values.out, seeds, values.steps, extra, values.address,
              values.cpus_per_trial, values.retries)
  except SweepFailed as e:
    sys.exit(f'{e} (each folder\'s train.log; the same command runs them again)')
  print(f'{len(table)} trials done in {time.time() - start:.0f} s; '
        f'{os.path.join(values.out, summary.SUMMARY)}')


if __name__ == '__main__':
  define_flags()
  command_line.run(main, 'agents.sweep', (SweepSettingsError,))
