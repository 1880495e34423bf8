"""Checks of number options, each with one error message that names the option and its unit."""

import math
import numbers


def _finite(value):
  return isinstance(value, numbers.Real) and math.isfinite(value)


def _unit(unit):
  return f' [{unit}]' if unit else ''


def nonnegative(name, value, unit=None):
  """`value` as a float if it is a finite real number >= 0, else ValueError."""
  if not (_finite(value) and value >= 0):
    raise ValueError(f'{name} must be a finite number >= 0{_unit(unit)}, got {value!r}')
  return float(value)


def probability(name, value):
  """`value` as a float if it is a share in [0, 1], else ValueError."""
  if not (_finite(value) and 0 <= value <= 1):
    raise ValueError(f'{name} must be in [0, 1], got {value!r}')
  return float(value)


def interval(name, value, unit=None, lowest=-math.inf):
  """`value` as (low, high) floats if it is two finite real numbers with
  `lowest` <= low <= high, else ValueError."""
  try:
    pair = tuple(value)
  except TypeError:
    pair = ()
  if not (len(pair) == 2 and all(map(_finite, pair)) and lowest <= pair[0] <= pair[1]):
    bound = '' if lowest == -math.inf else f'{lowest:g} <= '
    raise ValueError(f'{name} must be two finite numbers {bound}low <= high{_unit(unit)}, '
                     f'got {value!r}')
  return float(pair[0]), float(pair[1])
