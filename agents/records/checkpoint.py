"""Training checkpoints: everything needed to resume, saved atomically, loaded without code."""

import os

import numpy as np
import torch

from agents.records.atomic import write_atomically

CHECKPOINT = 'checkpoint.pt'
REPLAY = 'replay.pt'


class CheckpointError(RuntimeError):
  """A checkpoint is missing, truncated or corrupt."""


def save(path, state):
  """Writes the dict of tensors and plain values `state` to `path` atomically."""
  write_atomically(path, lambda tmp: torch.save(state, tmp))


def load(path):
  """The dict saved at `path`; `torch.load(weights_only=True)`, so no code runs from the file."""
  if not os.path.isfile(path):
    raise CheckpointError(f'no checkpoint at {path}')
  try:
    return torch.load(path, weights_only=True)
  except Exception as e:  # torch raises several types for a damaged archive.
    raise CheckpointError(f'checkpoint {path} is truncated or corrupt: {e}') from e


def numpy_rng_state(random_state):
  """`np.random.RandomState.get_state()` as tensors and plain values."""
  name, keys, pos, has_gauss, cached = random_state.get_state()
  return {'name': name, 'keys': torch.from_numpy(keys.astype(np.int64)), 'pos': int(pos),
          'has_gauss': int(has_gauss), 'cached_gaussian': float(cached)}


def set_numpy_rng_state(random_state, state):
  random_state.set_state((state['name'], state['keys'].numpy().astype(np.uint32), state['pos'],
                          state['has_gauss'], state['cached_gaussian']))
