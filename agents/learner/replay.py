"""Replay of the most recent transitions, in one preallocated tensor."""

import torch


class Replay:
  """A ring buffer of (obs, action, reward, next_obs, discount); the oldest is overwritten."""

  FIELDS = ('obs', 'action', 'reward', 'next_obs', 'discount')

  def __init__(self, capacity, obs_size, action_size):
    if capacity < 1:
      raise ValueError(f'capacity must be >= 1, got {capacity}')
    self.capacity = int(capacity)
    # One row per transition, so that a batch is one gather, not one per field (BUILD_NOTES);
    # each field is a view of its columns, reward and discount of one.
    self.data = torch.zeros(capacity, 2 * obs_size + action_size + 2)
    self._columns = []
    start = 0
    for name, width in zip(self.FIELDS, (obs_size, action_size, None, obs_size, None)):
      if width is None:  # a scalar field: one column, indexed to 1-D
        columns, width = start, 1
      else:
        columns = slice(start, start + width)
      self._columns.append(columns)
      setattr(self, name, self.data[:, columns])
      start += width
    self.size = 0
    self.cursor = 0

  def __len__(self):
    return self.size

  def add(self, obs, action, reward, next_obs, discount):
    i = self.cursor
    self.obs[i] = obs
    self.action[i] = action
    self.reward[i] = reward
    self.next_obs[i] = next_obs
    self.discount[i] = discount
    self.cursor = (i + 1) % self.capacity
    self.size = min(self.size + 1, self.capacity)

  def sample(self, batch_size, generator=None):
    """A uniformly drawn batch: a tuple of tensors in `FIELDS` order (views of one gather)."""
    if self.size == 0:
      raise ValueError('cannot sample from an empty replay')
    rows = self.data[torch.randint(self.size, (batch_size,), generator=generator)]
    return tuple(rows[:, columns] for columns in self._columns)

  def state_dict(self):
    n = self.size
    state = {name: getattr(self, name)[:n].clone() for name in self.FIELDS}
    state.update(capacity=self.capacity, size=n, cursor=self.cursor)
    return state

  def load_state_dict(self, state):
    if state['capacity'] != self.capacity:
      raise ValueError(f'replay capacity {state["capacity"]} != {self.capacity}')
    n = state['size']
    for name in self.FIELDS:
      getattr(self, name)[:n] = state[name]
    self.size, self.cursor = n, state['cursor']

  def load_recent(self, state):
    """Fills this replay with the most recent transitions of `state` (any capacity) that fit."""
    n, cursor = state['size'], state['cursor']
    keep = min(n, self.capacity)
    # A full ring's newest entry is just before its cursor; a filling one's is at size − 1.
    newest = cursor if n == state['capacity'] else n
    order = torch.arange(newest - keep, newest) % n  # oldest kept first
    for name in self.FIELDS:
      getattr(self, name)[:keep] = state[name][order]
    self.size, self.cursor = keep, keep % self.capacity
