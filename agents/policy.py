"""Policy files: the actor's weights (safetensors) and a JSON sidecar that describes them.

`load(path)` returns a callable from s_t ∈ R^14 to the deterministic action tanh(mean) ∈ [-1, 1]^2.
Loading never executes code from the file: safetensors holds tensors only.
"""

import json
import os

import numpy as np
import safetensors.torch
import torch

from agents.learner.sac import Actor, Config
from agents.records import checkpoint
from agents.records.atomic import write_atomically
from biped_suite import observation
from biped_suite.walker import ACTUATOR_FORCE

FORMAT = 'biped_suite.policy/1'
BUILTINS = ('zero', 'random')
# The actors of a training checkpoint: the one training evaluates, gates and saves (the average
# of the learner's weights with --actor_average_rate, else the learner's), and the learner's.
CHECKPOINT_ACTORS = ('evaluated', 'learner')


class PolicyFileError(ValueError):
  """A policy file or its sidecar is missing, malformed, or does not match the model."""


def sidecar_path(path):
  return os.path.splitext(path)[0] + '.json'


def save(path, actor, config=None, extra=None):
  """Writes `actor`'s weights to `path` (.safetensors) and its description beside it (.json):
  the run's `config`, and the items of `extra` (such as the gate's verdict) at the top level."""
  meta = {
      'format': FORMAT,
      'observation': list(observation.STATE_NAMES),
      'action': ['a_r', 'a_l'],
      'action_scale_newton': ACTUATOR_FORCE,
      'hidden': actor.head.in_features,
      'config': config or {},
      **(extra or {}),
  }
  state = {k: v.detach().contiguous() for k, v in actor.state_dict().items()}
  write_atomically(path, lambda tmp: safetensors.torch.save_file(state, tmp))
  def write_sidecar(tmp):
    with open(tmp, 'w') as f:
      json.dump(meta, f, indent=2)
  write_atomically(sidecar_path(path), write_sidecar)


class Policy:
  """s_t (14,) or (batch, 14) -> deterministic actions (2,) or (batch, 2), numpy float64."""

  def __init__(self, actor, meta):
    self.actor = actor.eval()
    self.meta = meta

  def __call__(self, state):
    state = np.asarray(state, np.float32)
    with torch.no_grad():
      return self.actor(torch.from_numpy(state)).numpy().astype(np.float64)


class ConstantPolicy:
  """The built-in `zero` policy: a = 0 for any state."""

  meta = {'format': FORMAT, 'builtin': 'zero'}

  def __call__(self, state):
    return np.zeros(np.shape(state)[:-1] + (observation.ACTION_SIZE,))


class RandomPolicy:
  """The built-in `random` policy: a ~ U[-1, 1]^2, from its own seeded generator."""

  meta = {'format': FORMAT, 'builtin': 'random'}

  def __init__(self, seed=0):
    self._rng = np.random.default_rng(seed)

  def __call__(self, state):
    return self._rng.uniform(-1, 1, np.shape(state)[:-1] + (observation.ACTION_SIZE,))


def load(path, seed=0):
  """A policy callable from a policy file, or the built-in 'zero' / 'random' (seeded by `seed`)."""
  if path == 'zero':
    return ConstantPolicy()
  if path == 'random':
    return RandomPolicy(seed)
  if not os.path.isfile(path):
    raise PolicyFileError(f'no policy file at {path!r} (or use a built-in: {BUILTINS})')
  try:
    with open(sidecar_path(path)) as f:
      meta = json.load(f)
  except (OSError, json.JSONDecodeError) as e:
    raise PolicyFileError(f'cannot read the sidecar {sidecar_path(path)!r}: {e}') from e
  if meta.get('format') != FORMAT or meta.get('observation') != list(observation.STATE_NAMES):
    raise PolicyFileError(f'{sidecar_path(path)!r} is not a {FORMAT} sidecar for s_t = '
                          f'{observation.STATE_NAMES}')
  try:
    state = safetensors.torch.load_file(path)
    actor = Actor(observation.OBSERVATION_SIZE, observation.ACTION_SIZE, int(meta['hidden']))
    actor.load_state_dict(state)
  except Exception as e:  # safetensors raises several types for a damaged file.
    raise PolicyFileError(f'{path!r} is not a readable policy file: {e}') from e
  return Policy(actor, meta)


def checkpoint_actor(path, which):
  """(actor, run config, step) of the training checkpoint at `path`; `which` is one of
  CHECKPOINT_ACTORS."""
  if which not in CHECKPOINT_ACTORS:
    raise ValueError(f'the actor must be one of {CHECKPOINT_ACTORS}, got {which!r}')
  state = checkpoint.load(path)
  try:
    weights, config = state['agent'], state['config']
    name = 'actor_average' if which == 'evaluated' and 'actor_average' in weights else 'actor'
    actor = Actor(observation.OBSERVATION_SIZE, observation.ACTION_SIZE,
                  int(config.get('hidden', Config.hidden)))
    actor.load_state_dict(weights[name])
  except (KeyError, TypeError, RuntimeError) as e:
    raise checkpoint.CheckpointError(f'{path} does not hold a training run\'s actor: {e!r}') from e
  return actor, config, state['step']
