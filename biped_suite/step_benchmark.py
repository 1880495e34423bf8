"""Environment cost against raw physics: `python -m biped_suite.step_benchmark`.

Prints, from one run, control steps/s of the `walk` environment with a fixed random action
sequence, the raw `mujoco.mj_step` rate on the same compiled model with the same number of
substeps per control step, and their ratio (environment cost / raw physics cost). The two are
measured in turns, so that a slow spell of a shared machine falls on both; each is the best of
its `--repeats` turns.
"""

import time

import mujoco
import numpy as np
from absl import app, flags

from biped_suite import suite, tasks

_STEPS = flags.DEFINE_integer('steps', 5000, 'Control steps per measurement.')
_REPEATS = flags.DEFINE_integer('repeats', 5, 'Measurements of each; the best is reported.')


def environment_rate(env, actions):
  """Control steps/s of `env.step` over `actions`, resetting at episode ends."""
  env.reset()
  start = time.perf_counter()
  for action in actions:
    if env.step(action).last():
      env.reset()
  return len(actions) / (time.perf_counter() - start)


def raw_rate(env, n_sub_steps, actions):
  """Control steps/s of bare `mj_step` calls, `n_sub_steps` per control step, on the
  environment's compiled model from its initial state (both feet on the ground), resetting
  to it wherever the environment's episodes end."""
  model = env.physics.model.ptr
  pitch = env.physics.bind(env.task.walker.joint('root_pitch')).qposadr
  initial = mujoco.MjData(model)
  env.reset()
  mujoco.mj_copyData(initial, model, env.physics.data.ptr)
  data = mujoco.MjData(model)
  mujoco.mj_copyData(data, model, initial)
  start = time.perf_counter()
  for action in actions:
    data.ctrl[:] = action
    mujoco.mj_step(model, data, nstep=n_sub_steps)
    if abs(data.qpos[pitch]) > tasks.FALL_ANGLE:  # a fall ends the environment's episode too
      mujoco.mj_copyData(data, model, initial)
  return len(actions) / (time.perf_counter() - start)


def main(argv):
  del argv
  env = suite.load('passive_biped', 'walk', task_kwargs={'random': 0})
  actions = np.random.RandomState(0).uniform(-1, 1, size=(_STEPS.value, 2))
  n_sub_steps = round(env.control_timestep() / env.physics.timestep())
  env_rates, raw_rates = [], []
  for _ in range(_REPEATS.value):
    env_rates.append(environment_rate(env, actions))
    raw_rates.append(raw_rate(env, n_sub_steps, actions))
  env_best, raw_best = max(env_rates), max(raw_rates)
  print(f'substeps per control step: {n_sub_steps}')
  print(f'environment walk: {env_best:9.0f} control steps/s')
  print(f'raw mj_step:      {raw_best:9.0f} control steps/s')
  print(f'ratio (env cost / raw cost): {raw_best / env_best:.2f}')


if __name__ == '__main__':
  app.run(main)
