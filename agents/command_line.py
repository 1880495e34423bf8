"""How the binaries end on a user's mistake: one line naming it on stderr and exit status 2, no
traceback. Errors of the code itself still end with theirs."""

import sys

from absl import app

USAGE_EXIT = 2


def run(main, program, user_errors=()):
  """`absl.app.run(main)`, where `app.UsageError` and `user_errors` raised by `main` are reported
  as `program: message`."""
  def guarded(argv):
    try:
      return main(argv)
    except (app.UsageError, *user_errors) as e:
      print(f'{program}: {e}', file=sys.stderr)
      sys.exit(USAGE_EXIT)
  app.run(guarded)
