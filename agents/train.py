r"""Trains SAC on the passive biped: what a bare command runs is the project's recipe, the
defaults that --help shows; --recipe=paper reads §2.3 and Table 2 literally, and
--recipe=lp3_at_600k is the shipped policy's recipe.

    python -m agents.train --workdir=runs/default                  # the project's recipe
    python -m agents.train --workdir=runs/default --resume         # continue after a stop
    python -m agents.train --workdir=runs/paper --recipe=paper     # Table 2 read literally

Writes to --workdir: `log.csv` (one row per episode), `eval.csv` (periodic evaluation at
ω_v ∈ {0, 1, 2.5}, and the gate's verdict), `checkpoint.pt` (+ `replay.pt`) every
--checkpoint_every steps, the current actor as `policy.safetensors` + `policy.json`, and the
first evaluated actor that passes the gate as `best.safetensors` + `best.json`. The actor
evaluated and saved is the learner's, or with --actor_average_rate an average of its weights.
A progress line goes to stderr.
"""

import os

from absl import app, flags

from agents import command_line
from agents.records import checkpoint
from agents.training import loop, options

FLAGS = flags.FLAGS
options.define_flags(FLAGS)
flags.adopt_module_key_flags(options)  # --help lists them, not only --helpfull


def main(argv):
  del argv
  if not FLAGS.workdir:
    raise app.UsageError('--workdir is required')
  ckpt_path = os.path.join(FLAGS.workdir, checkpoint.CHECKPOINT)
  try:
    # --resume continues the run as it was recorded; only the flags given may differ from it.
    recorded = (checkpoint.load(ckpt_path)['config']
                if FLAGS.resume and os.path.exists(ckpt_path) else None)
    args = options.from_flags(FLAGS, recorded)
    loop.build_curriculum(args)  # a bad schedule is refused before the workdir is made
  except (ValueError, checkpoint.CheckpointError) as e:
    raise app.UsageError(str(e)) from e
  loop.train(args)


if __name__ == '__main__':
  command_line.run(main, 'agents.train')
