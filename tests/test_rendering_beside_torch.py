"""Offscreen rendering, torch's optimiser and its compiler stack, in one process.

With MUJOCO_GL=egl or osmesa, importing dm_control loads Mesa's driver and its LLVM; the CUDA
build of torch then imports triton (`torch.optim.Adam` does, through `torch._dynamo`), whose
own LLVM crashed on load (SIGSEGV) until `agents.triton_isolation`. Each case runs in a fresh
interpreter, the order of a training script that renders: the suite first, then the agent and
torch, then a frame.
"""

import importlib.util
import os
import subprocess
import sys

import pytest

SCRIPT = r'''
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
mapped = open('/proc/self/maps').read()
assert BACKEND_LIBRARY in mapped, 'the backend library is not loaded'
import agents.sac  # the agent, as the trainer imports it
import torch
import torch._dynamo, torch._inductor  # torch's compiler stack
from torch.utils._triton import has_triton_package
parameter = torch.zeros(2, requires_grad=True)
optimiser = torch.optim.Adam([parameter], lr=0.1)
parameter.sum().backward()
optimiser.step()
assert torch.all(parameter < 0)
frame = env.physics.render(48, 64, camera_id='passive_biped/side')
assert frame.shape == (48, 64, 3) and frame.std() > 0, 'a blank frame'
print('ok', 'triton' if has_triton_package() else 'no-triton')
'''

LIBRARIES = {'egl': 'libEGL', 'osmesa': 'libOSMesa'}


@pytest.mark.parametrize('backend', sorted(LIBRARIES))
def test_render_train_and_import_torch_compiler_in_one_process(backend):
  script = f'BACKEND_LIBRARY = {LIBRARIES[backend]!r}\n' + SCRIPT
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
