"""The check of a number option that must be finite and >= 0, with one error message."""

import math
import numbers


def nonnegative(name, value, unit=None):
  """`value` as a float if it is a finite real number >= 0, else a ValueError that names `name`
  and its `unit` (for example 'm')."""
  if not (isinstance(value, numbers.Real) and math.isfinite(value) and value >= 0):
    unit = f' [{unit}]' if unit else ''
    raise ValueError(f'{name} must be a finite number >= 0{unit}, got {value!r}')
  return float(value)
