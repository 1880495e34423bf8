"""The SAC agent for the passive biped (torch). It steps the suite through `suite.load` and
dm_env's TimeStep, and reads only the suite's public names (observation layout, mirror maps,
actuator scale, default starts)."""

import os

# Without MUJOCO_GL, dm_control picks GLFW, which without a display cannot render and warns at
# import. On such a machine the agent's processes name no renderer; MUJOCO_GL=egl renders.
if 'MUJOCO_GL' not in os.environ and not (os.environ.get('DISPLAY')
                                          or os.environ.get('WAYLAND_DISPLAY')):
  os.environ['MUJOCO_GL'] = 'disable'
