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
    self.knots = tuple(knots)
    self._times = np.array(times)
    self._values = np.array([v for _, v in knots])

  def initialize_episode(self, random_state):
    del random_state

  def __call__(self, time):
    return float(np.interp(time, self._times, self._values))


class Uniform:
  """ω_v drawn uniformly from [low, high] at the start of every episode (§2.3.2)."""

  def __init__(self, low, high):
    self.set_range(low, high)
    self.value = self.low

  def set_range(self, low, high):
    low, high = _check_value(low), _check_value(high)
    if high < low:
      raise ValueError(f'omega_v range needs low <= high, got ({low}, {high})')
    self.low, self.high = low, high

  def initialize_episode(self, random_state):
    self.value = float(random_state.uniform(self.low, self.high))

  def __call__(self, time):
    del time
    return self.value
