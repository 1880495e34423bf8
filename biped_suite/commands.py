"""Speed commands ω_v: constant, a schedule of (time, value) knots, or a per-episode draw."""

import math

import numpy as np


def _check_value(value):
  if not (isinstance(value, (int, float, np.floating)) and math.isfinite(value) and value >= 0):
    raise ValueError(f'omega_v must be a finite number >= 0, got {value!r}')
  return float(value)


class Constant:
  """ω_v fixed for the whole episode."""

  def __init__(self, value):
    self.value = _check_value(value)

  def initialize_episode(self, random_state):
    del random_state

  def __call__(self, time):
    del time
    return self.value


class Schedule:
  """ω_v(t) interpolated linearly between (time [s], value) knots, constant outside them."""

  def __init__(self, knots):
    knots = [(float(t), _check_value(v)) for t, v in knots]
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
  """ω_v drawn uniformly from [low, high] at the start of every episode (§2.3.2); with
  probability `low_probability` the episode gets ω_v = low instead (0: the paper)."""

  def __init__(self, low, high, low_probability=0.0):
    if not (isinstance(low_probability, (int, float)) and 0.0 <= low_probability <= 1.0):
      raise ValueError(f'low_probability must be in [0, 1], got {low_probability!r}')
    self.low_probability = float(low_probability)
    self.set_range(low, high)
    self.value = self.low

  def set_range(self, low, high):
    low, high = _check_value(low), _check_value(high)
    if high < low:
      raise ValueError(f'omega_v range needs low <= high, got ({low}, {high})')
    self.low, self.high = low, high

  def initialize_episode(self, random_state):
    # Without a low share no extra number is drawn: the paper's stream stays as it was.
    if self.low_probability and random_state.uniform() < self.low_probability:
      self.value = self.low
    else:
      self.value = float(random_state.uniform(self.low, self.high))

  def __call__(self, time):
    del time
    return self.value
