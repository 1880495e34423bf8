"""A small dm_env task SAC must learn in CI: balance an inverted pendulum near upright."""

import dm_env
import numpy as np
from dm_env import specs

GRAVITY_OVER_LENGTH = 10.0  # g/l [1/s²]
TORQUE_GAIN = 20.0          # angular acceleration per unit action [rad/s²]
TIMESTEP = 0.05             # [s]
FALL_ANGLE = 0.8            # |θ| beyond this ends the episode with discount 0 [rad]
EPISODE_STEPS = 200


class Balance(dm_env.Environment):
  """θ'' = (g/l)·sin θ + gain·a; reward 1 − θ² per step while |θ| <= 0.8 rad."""

  def __init__(self, seed=0):
    self._rng = np.random.RandomState(seed)
    self._state = np.zeros(2)
    self._steps = 0

  def reset(self):
    self._state = np.array([self._rng.uniform(-0.3, 0.3), self._rng.uniform(-0.3, 0.3)])
    self._steps = 0
    return dm_env.restart(self._state.copy())

  def step(self, action):
    theta, omega = self._state
    torque = TORQUE_GAIN * float(np.clip(np.asarray(action).reshape(-1)[0], -1, 1))
    omega += TIMESTEP * (GRAVITY_OVER_LENGTH * np.sin(theta) + torque)
    theta += TIMESTEP * omega
    self._state = np.array([theta, omega])
    self._steps += 1
    reward = 1.0 - theta**2
    if abs(theta) > FALL_ANGLE:
      return dm_env.termination(reward, self._state.copy())
    if self._steps >= EPISODE_STEPS:
      return dm_env.truncation(reward, self._state.copy())
    return dm_env.transition(reward, self._state.copy())

  def observation_spec(self):
    return specs.Array((2,), np.float64, 'state')

  def action_spec(self):
    return specs.BoundedArray((1,), np.float64, -1.0, 1.0, 'torque')
