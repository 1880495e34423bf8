"""A single progress line on stderr: rewritten in place on a terminal, one line per update in
a log file (at most every `every` seconds)."""

import sys
import time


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
