"""The progress line: throttled, and its text built only when it is written."""

import io
import time

from agents.records.progress import Clock, ProgressLine, format_duration, training_status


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


def test_training_status_shows_no_return_before_an_episode_ends_and_no_eta_before_a_rate():
  first = training_status(1, 2000, 'LP1', 0, None, steps_done=0, elapsed=0.0)
  assert first == 'step 1/2000 (0.1%) LP1 episode 0'
  later = training_status(1000, 4000, 'LP1', 1, -3.25, steps_done=1000, elapsed=10.0)
  assert later == 'step 1000/4000 (25.0%) LP1 episode 1 return -3.2 | 100 steps/s | ETA 0h00m30s'
  # A slow start (a long first step) or too few steps give no rate yet.
  for steps_done, elapsed in ((1, 30.0), (999, 30.0), (5000, 9.9)):
    text = training_status(1000, 4000, 'LP2', 2, 1.0, steps_done=steps_done, elapsed=elapsed)
    assert 'ETA' not in text and 'steps/s' not in text and 'return 1.0' in text


def test_format_duration():
  assert format_duration(3723.9) == '1h02m03s'


def test_clock_counts_the_run_before_this_process_and_rates_from_the_first_step(monkeypatch):
  now = [1000.0]
  monkeypatch.setattr(time, 'time', lambda: now[0])
  clock = Clock(wall_before=50.0)
  now[0] += 30.0  # start-up: the second processes, the first step
  assert clock.since_first_step(301) == (0, 0.0)
  now[0] += 4.0
  assert clock.wall_s() == 84.0
  assert clock.since_first_step(701) == (400, 4.0)
