"""Replay of the most recent transitions, in one preallocated tensor, with n-step returns."""

import torch


class Replay:
  """A ring buffer of (obs, action, reward, next_obs, discount, last); the oldest is overwritten.

  `last` marks a transition that ends its episode (a fall, or the time limit), so that an
  n-step return (`n_step` > 1) stops there. With `n_step` = 1 a batch is the drawn transitions
  themselves.
  """

  FIELDS = ('obs', 'action', 'reward', 'next_obs', 'discount', 'last')
  SAMPLED = FIELDS[:5]  # what `sample` returns

  def __init__(self, capacity, obs_size, action_size, n_step=1, gamma=0.99):
    if capacity < 1:
      raise ValueError(f'capacity must be >= 1, got {capacity}')
    if n_step < 1:
      raise ValueError(f'n_step must be >= 1, got {n_step}')
    self.capacity, self.n_step, self.gamma = int(capacity), int(n_step), float(gamma)
    # One row per transition, so that a batch is one gather, not one per field (BUILD_NOTES);
    # each field is a view of its columns, reward, discount and last of one.
    self.data = torch.zeros(capacity, 2 * obs_size + action_size + 3)
    self._columns = {}  # field: its columns of `data`
    start = 0
    for name, width in zip(self.FIELDS, (obs_size, action_size, None, obs_size, None, None)):
      if width is None:  # a scalar field: one column, indexed to 1-D
        columns, width = start, 1
      else:
        columns = slice(start, start + width)
      self._columns[name] = columns
      setattr(self, name, self.data[:, columns])
      start += width
    self.size = 0
    self.cursor = 0

  def __len__(self):
    return self.size

  def add(self, obs, action, reward, next_obs, discount, last=False):
    i = self.cursor
    self.obs[i] = obs
    self.action[i] = action
    self.reward[i] = reward
    self.next_obs[i] = next_obs
    self.discount[i] = discount
    self.last[i] = float(last)
    self.cursor = (i + 1) % self.capacity
    self.size = min(self.size + 1, self.capacity)

  def sample(self, batch_size, generator=None):
    """A uniformly drawn batch: a tuple of tensors in `SAMPLED` order (with `n_step` = 1,
    views of one gather).

    With `n_step` = n > 1, the reward is the discounted sum of the drawn transition's reward
    and those of up to n − 1 that follow it in its episode (fewer at the episode's end or the
    newest transition), the next observation that of the last one summed, and the discount
    γ^(m−1)·d of the m summed (d: the last one's), so that a TD target r + γ·discount·V(s')
    bootstraps after γ^m.
    """
    if self.size == 0:
      raise ValueError('cannot sample from an empty replay')
    index = torch.randint(self.size, (batch_size,), generator=generator)
    rows = self.data[index]
    if self.n_step == 1:
      return tuple(rows[:, self._columns[name]] for name in self.SAMPLED)
    return self._n_step(index, rows)

  def _n_step(self, index, rows):
    offsets = torch.arange(self.n_step)
    ahead = (self.cursor - 1 - index) % self.capacity  # transitions after each, to the newest
    following = (index[:, None] + offsets) % self.capacity  # (batch, n)
    ends = self.last[following]
    ended_before = torch.cumsum(ends, 1) - ends
    summed = (offsets <= ahead[:, None]) & (ended_before == 0)  # contiguous from offset 0
    steps = summed.sum(1)  # m >= 1
    powers = self.gamma ** offsets.to(rows.dtype)
    reward = (self.reward[following] * powers * summed).sum(1)
    final = following[torch.arange(len(index)), steps - 1]
    discount = self.discount[final] * self.gamma ** (steps - 1).to(rows.dtype)
    obs, action = rows[:, self._columns['obs']], rows[:, self._columns['action']]
    return obs, action, reward, self.next_obs[final], discount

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
      getattr(self, name)[:n] = self._field(state, name)
    self.size, self.cursor = n, state['cursor']

  def load_recent(self, state):
    """Fills this replay with the most recent transitions of `state` (any capacity) that fit."""
    n, cursor = state['size'], state['cursor']
    keep = min(n, self.capacity)
    # A full ring's newest entry is just before its cursor; a filling one's is at size − 1.
    newest = cursor if n == state['capacity'] else n
    order = torch.arange(newest - keep, newest) % n  # oldest kept first
    for name in self.FIELDS:
      getattr(self, name)[:keep] = self._field(state, name)[order]
    self.size, self.cursor = keep, keep % self.capacity

  @staticmethod
  def _field(state, name):
    """A field of a saved `state`; a replay saved before `last` existed marks no episode end
    (its n-step returns may then run across one)."""
    if name == 'last' and name not in state:
      return torch.zeros_like(state['discount'])
    return state[name]
