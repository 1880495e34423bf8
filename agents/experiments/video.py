"""A GIF of the biped from the side camera."""

import os

from agents import policy as policy_lib
from agents.experiments import plots
from agents.experiments.trial_runner import TRANSITIONS, ExperimentError, environment_options
from biped_suite import flatten, suite

WALK, RUN = suite.WALK_COMMAND, suite.RUN_COMMAND


def run(policy_path, out, config, fps=25, size=(240, 320)):
  """A GIF of `scenario` from the side camera, rendered offscreen (MUJOCO_GL=egl or osmesa)."""
  scenario, duration = config['scenario'], config['duration']
  plt = plots.pyplot()
  from matplotlib import animation  # pylint: disable=g-import-not-at-top
  if scenario in TRANSITIONS:
    task, kwargs = 'transition', {'profile': scenario}
  else:
    task, kwargs = 'command', {'omega_v': WALK if scenario == 'walk' else RUN}
  act = policy_lib.load(policy_path)
  env = suite.load('passive_biped', task, task_kwargs={**environment_options(act), **kwargs},
                   environment_kwargs={'time_limit': duration})
  every = max(1, round(1 / (fps * env.control_timestep())))
  frames = []
  time_step, steps = env.reset(), 0
  try:
    env.physics.render(8, 8, camera_id='passive_biped/side')
  except RuntimeError as e:  # dm_control's, with no usable OpenGL backend
    raise ExperimentError(
        f'the video renders offscreen: set MUJOCO_GL=egl (or osmesa) ({e})') from e
  while not time_step.last():
    if steps % every == 0:
      frames.append(env.physics.render(*size, camera_id='passive_biped/side'))
    time_step = env.step(act(flatten(time_step.observation)))
    steps += 1
  fig = plt.figure(figsize=(size[1] / 100, size[0] / 100), dpi=100)
  image = fig.figimage(frames[0])
  writer = animation.PillowWriter(fps=fps)
  path = os.path.join(out, f'{scenario}.gif')
  with writer.saving(fig, path, dpi=100):
    for frame in frames:
      image.set_data(frame)
      writer.grab_frame()
  plt.close('all')
  print(f'{len(frames)} frames of {scenario}: {os.path.basename(path)}')
  return os.path.basename(path)
