"""Run a policy on a biped environment: one episode, distance covered and whether it fell."""

import dataclasses

import biped_suite
from biped_suite import signals


@dataclasses.dataclass
class Episode:
  """What one rollout did: `distance` [m], `duration` [s], `fell`, `episode_return`."""
  distance: float
  duration: float
  fell: bool
  episode_return: float

  @property
  def mean_speed(self):
    """Average forward speed [m/s]."""
    return self.distance / self.duration if self.duration else 0.0


def hip_x(env):
  """Horizontal hip position [m]."""
  return float(signals.hip_x(env.physics))


def run_episode(env, policy, until=None, recorder=None):
  """Runs `policy` (s_t -> a_t) from `env.reset()` until the episode ends or `until(env)`.

  With a `biped_suite.trace.Recorder`, records the start and every control step (with the
  command ω_v the step's action was chosen under).
  """
  time_step = env.reset()
  state = biped_suite.flatten(time_step.observation)
  if recorder is not None:
    recorder.record(env.physics, state[biped_suite.OMEGA_V])
  episode_return, steps = 0.0, 0
  while not time_step.last():
    time_step = env.step(policy(state))
    episode_return += time_step.reward
    steps += 1
    if recorder is not None:
      recorder.record(env.physics, state[biped_suite.OMEGA_V])
    state = biped_suite.flatten(time_step.observation)
    if until is not None and until(env):
      break
  fell = time_step.last() and time_step.discount == 0.0
  return Episode(hip_x(env), steps * env.control_timestep(), bool(fell), episode_return)
