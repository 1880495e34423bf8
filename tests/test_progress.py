"""The progress line: throttled, and its text built only when it is written."""

import io

from agents.progress import ProgressLine


def test_progress_line_writes_at_most_every_interval_and_builds_text_lazily():
  stream = io.StringIO()
  line = ProgressLine(every=3600.0, stream=stream)
  built = []

  def text():
    built.append(1)
    return f'line {len(built)}'

  for _ in range(100):
    line.show(text)
  line.show(text, force=True)
  assert stream.getvalue() == 'line 1\nline 2\n'  # the first call, then the forced one
  assert len(built) == 2
