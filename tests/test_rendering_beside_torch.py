"""The environment, offscreen rendering and any torch agent in one process, without `agents`.

With MUJOCO_GL=egl or osmesa, the renderer loads Mesa's driver and its LLVM; the CUDA build of
torch then imports triton (`torch.optim.Adam` does, through `torch._dynamo`), whose own LLVM
crashed on load (SIGSEGV) until `biped_suite.triton_isolation`. Each case runs in a fresh
interpreter, in the order of a user's script that renders: the suite first, a frame, then a
torch client (torch's optimiser and compiler stack, or stable-baselines3's SAC through Shimmy),
then another frame.
"""

import importlib.util
import os
import subprocess
import sys

import pytest

PRELUDE = r'''
import sys
from biped_suite import suite
from dm_control import _render
if _render.BACKEND is None:
  print('no-backend'); sys.exit(0)
env = suite.load('passive_biped', 'walk')
env.reset()
try:
  env.physics.render(8, 8, camera_id='passive_biped/side')
except Exception as e:  # no usable display for this backend on this machine
  print('no-backend', e); sys.exit(0)
assert BACKEND_LIBRARY in open('/proc/self/maps').read(), 'the backend library is not loaded'
assert 'agents' not in sys.modules
'''

CLIENTS = {
    'torch_compiler': r'''
import torch
import torch._dynamo, torch._inductor  # torch's compiler stack
parameter = torch.zeros(2, requires_grad=True)
optimiser = torch.optim.Adam([parameter], lr=0.1)
parameter.sum().backward()
optimiser.step()
assert torch.all(parameter < 0)
''',
    'stable_baselines3_sac': r'''
import gymnasium
from shimmy import DmControlCompatibilityV0
from stable_baselines3 import SAC
train_env = gymnasium.wrappers.FlattenObservation(DmControlCompatibilityV0(
    suite.load('passive_biped', 'train', task_kwargs={'random': 0})))
model = SAC('MlpPolicy', train_env, learning_starts=100, batch_size=32, seed=0, device='cpu')
model.learn(total_timesteps=300)
assert model.num_timesteps == 300
''',
}

EPILOGUE = r'''
from torch.utils._triton import has_triton_package
frame = env.physics.render(48, 64, camera_id='passive_biped/side')
assert frame.shape == (48, 64, 3) and frame.std() > 0, 'a blank frame'
assert 'agents' not in sys.modules
print('ok', 'triton' if has_triton_package() else 'no-triton')
'''

LIBRARIES = {'egl': 'libEGL', 'osmesa': 'libOSMesa'}


@pytest.mark.parametrize('client', sorted(CLIENTS))
@pytest.mark.parametrize('backend', sorted(LIBRARIES))
def test_a_torch_client_renders_and_learns_beside_the_environment(backend, client):
  if client == 'stable_baselines3_sac':
    for package in ('stable_baselines3', 'shimmy'):
      if importlib.util.find_spec(package) is None:
        pytest.fail(f"{package} is missing: install the test extra (pip install -e '.[test]')")
  script = f'BACKEND_LIBRARY = {LIBRARIES[backend]!r}\n' + PRELUDE + CLIENTS[client] + EPILOGUE
  # dm_control sets PYOPENGL_PLATFORM for the backend it loads; this process may hold another's.
  env = {k: v for k, v in os.environ.items() if k != 'PYOPENGL_PLATFORM'}
  result = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                          env={**env, 'MUJOCO_GL': backend}, timeout=300)
  assert result.returncode == 0, f'exit {result.returncode}:\n{result.stderr[-3000:]}'
  if result.stdout.startswith('no-backend'):
    pytest.skip(f'MUJOCO_GL={backend} is not available here')
  assert result.stdout.startswith('ok'), result.stdout + result.stderr[-3000:]
  # Where triton is installed (the CUDA builds of torch), the child must have loaded it: the
  # case that crashed. Without it (the CPU builds) the case is rendering beside torch only.
  expected = 'triton' if importlib.util.find_spec('triton') else 'no-triton'
  assert result.stdout.split()[1] == expected, result.stdout


def test_the_suite_opens_triton_apart_only_for_a_renderer_that_loads_mesa():
  script = r'''
import os, sys
from biped_suite import triton_isolation
print(triton_isolation.preload(), 'triton' in sys.modules, 'torch' in sys.modules)
'''
  headless = {k: v for k, v in os.environ.items()
              if k not in ('DISPLAY', 'WAYLAND_DISPLAY', 'MUJOCO_GL')}
  for backend, loads in (('egl', True), ('osmesa', True), ('disable', False), ('glfw', False),
                         (None, False)):  # GLFW, dm_control's default, without a display
    env = headless if backend is None else {**headless, 'MUJOCO_GL': backend}
    result = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                            env=env, timeout=120, check=True)
    installed = importlib.util.find_spec('triton') is not None
    # The library is opened, but neither triton's Python package nor torch is imported.
    assert result.stdout.split() == [str(loads and installed), 'False', 'False'], backend
