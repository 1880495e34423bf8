"""A single progress line on stderr: rewritten in place on a terminal, one line per update in
a log file (at most every `every` seconds)."""

import sys
import time

# A rate (and so an ETA) is shown once this process has run this long and this many steps since
# its first step, so that start-up and the first step's wait are not in it.
RATE_MIN_SECONDS = 10.0  # [s]
RATE_MIN_STEPS = 1000


class ProgressLine:
  """Call `show(text)` often; it writes at most every `every` seconds (and always if `force`).
  `text` may be a function of no arguments, called only when the line is written."""

  def __init__(self, every=5.0, stream=None):
    self.every = every
    self.stream = stream or sys.stderr
    self._last = None
    self._tty = self.stream.isatty()

  def show(self, text, force=False):
    now = time.time()
    if not force and self._last is not None and now - self._last < self.every:
      return
    self._last = now
    if callable(text):
      text = text()
    self.stream.write(f'\r{text}\033[K' if self._tty else f'{text}\n')
    self.stream.flush()

  def close(self):
    if self._tty:
      self.stream.write('\n')


class Clock:
  """A run's wall time: seconds over every resumed part (`wall_s`), and the steps and seconds
  of this process since the first call of `since_first_step`, which give the progress line its
  rate."""

  def __init__(self, wall_before):
    """`wall_before`: seconds of the run before this process."""
    self.wall_before, self.start = wall_before, time.time()
    self.first = None  # (step, time) of the first `since_first_step`

  def wall_s(self):
    return self.wall_before + time.time() - self.start

  def since_first_step(self, step):
    """(steps, wall seconds) at `step` since the first call, which returns (0, 0.0)."""
    now = time.time()
    if self.first is None:
      self.first = (step, now)
    return step - self.first[0], now - self.first[1]


def format_duration(seconds):
  """'1h02m03s' from seconds."""
  seconds = int(seconds)
  return f'{seconds // 3600}h{seconds % 3600 // 60:02d}m{seconds % 60:02d}s'


def training_status(step, total, phase, episode, last_return, steps_done, elapsed):
  """The trainer's progress text.

  Args:
    step, total: environment steps so far and in all.
    phase: the curriculum phase's name.
    episode: episodes finished.
    last_return: the return of the last finished episode, or None before the first ends.
    steps_done, elapsed: steps and wall seconds of this process since its first step; the
      rate and the ETA are shown from RATE_MIN_STEPS and RATE_MIN_SECONDS.
  """
  text = f'step {step}/{total} ({100 * step / total:.1f}%) {phase} episode {episode}'
  if last_return is not None:
    text += f' return {last_return:.1f}'
  if elapsed >= RATE_MIN_SECONDS and steps_done >= RATE_MIN_STEPS:
    rate = steps_done / elapsed
    text += f' | {rate:.0f} steps/s | ETA {format_duration((total - step) / rate)}'
  return text
