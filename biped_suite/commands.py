"""Speed commands ω_v: constant, a schedule of (time, value) knots, or a per-episode draw."""

import numpy as np

from biped_suite import checks

RAMP_DURATION = 0.6          # [s] of a change of command: §3.5's transition ramp.
SWITCH_WINDOW = (2.0, 8.0)   # [s] of a 10 s training episode in which a command switch starts.


class Constant:
  """ω_v fixed for the whole episode."""

  def __init__(self, value):
    self.value = checks.nonnegative('omega_v', value)

  def initialize_episode(self, random_state):
    del random_state

  def __call__(self, time):
    del time
    return self.value


class Schedule:
  """ω_v(t) interpolated linearly between (time [s], value) knots, constant outside them."""

  def __init__(self, knots):
    knots = [(float(t), checks.nonnegative('omega_v', v)) for t, v in knots]
    if not knots:
      raise ValueError('a schedule needs at least one (time, value) knot')
    times = [t for t, _ in knots]
    if any(b < a for a, b in zip(times, times[1:])):
      raise ValueError(f'knot times must not decrease, got {times}')
    self._times = np.array(times)
    self._values = np.array([v for _, v in knots])

  def initialize_episode(self, random_state):
    del random_state

  def __call__(self, time):
    return float(np.interp(time, self._times, self._values))


class Uniform:
  """ω_v drawn uniformly from [low, high] at the start of every episode (§2.3.2).

  With probability `low_probability` the episode gets ω_v = low instead. With probability
  `switch_probability` its command also changes once: at a time drawn uniformly from
  SWITCH_WINDOW, it ramps over RAMP_DURATION to a second draw of the same kind. Both are 0 in
  the paper: one command, fixed for the episode.
  """

  def __init__(self, low, high, low_probability=0.0, switch_probability=0.0):
    self.set_low_probability(low_probability)
    self.set_switch_probability(switch_probability)
    self.set_range(low, high)
    self.value = self.low  # at the episode's start
    self._switch = None    # a `Schedule` from `value` to the second draw, in a switch episode

  def set_range(self, low, high):
    self.low, self.high = checks.interval('omega_v range', (low, high), lowest=0)

  def set_low_probability(self, low_probability):
    self.low_probability = checks.probability('low_probability', low_probability)

  def set_switch_probability(self, switch_probability):
    self.switch_probability = checks.probability('switch_probability', switch_probability)

  def initialize_episode(self, random_state):
    # Without a low share or switches no extra number is drawn: the paper's stream stays.
    self.value, self._switch = self._draw(random_state), None
    if self.switch_probability and random_state.uniform() < self.switch_probability:
      start = random_state.uniform(*SWITCH_WINDOW)
      self._switch = Schedule([(start, self.value),
                               (start + RAMP_DURATION, self._draw(random_state))])

  def _draw(self, random_state):
    if self.low_probability and random_state.uniform() < self.low_probability:
      return self.low
    return float(random_state.uniform(self.low, self.high))

  def __call__(self, time):
    return self.value if self._switch is None else self._switch(time)
