"""Per-model caches: values derived from a compiled MjModel, computed once per model."""

import functools
import weakref


def per_model(build):
  """Wraps `build(model)` so that it runs once per compiled `MjModel` (weakly keyed)."""
  cache = weakref.WeakKeyDictionary()

  @functools.wraps(build)
  def get(model):
    value = cache.get(model)
    if value is None:
      value = cache[model] = build(model)
    return value
  return get
