"""Triton's LLVM kept apart from Mesa's, so that any torch agent runs beside offscreen rendering.

With MUJOCO_GL=egl (or osmesa), dm_control's renderer loads Mesa's driver, which links a system
LLVM (`libLLVM-15.so` on Debian 12), into the process's global symbol scope. The CUDA builds of
torch ship triton, whose `libtriton.so` holds its own, newer LLVM with exported symbols. When
torch first imports triton (`torch.optim.Adam` does, through `torch._dynamo`), the dynamic
linker binds libtriton's LLVM globals to Mesa's copies, and an LLVM static initialiser in
libtriton crashes on the foreign object (SIGSEGV in `llvm::DebugCounter`).

`preload` opens libtriton.so with RTLD_DEEPBIND before dm_control is imported, so that it binds
to its own definitions first; torch's later `import triton` finds the library already loaded.
It opens the shared library only: neither triton's Python package nor torch is imported. Builds
of torch without triton (the CPU wheels), other platforms, MUJOCO_GL=disable, and GLFW (dm_control's
choice when MUJOCO_GL is unset) without a display need none of it.
"""

import ctypes
import importlib.util
import os

HEADLESS_BACKENDS = ('egl', 'osmesa')                # may load Mesa without a display
WINDOWED_BACKENDS = ('glfw', 'on', 'enable', 'enabled', 'true', '1', '')  # dm_control's names
_LIBRARY = os.path.join('_C', 'libtriton.so')
_loaded = []  # the handle, kept for the life of the process


def preload(backend=None):
  """Opens triton's libtriton.so with RTLD_DEEPBIND where triton is installed and `backend`
  (default: $MUJOCO_GL, unset meaning GLFW) may load Mesa; returns whether it is loaded."""
  if _loaded:
    return True
  backend = os.environ.get('MUJOCO_GL', '') if backend is None else backend
  display = os.environ.get('DISPLAY') or os.environ.get('WAYLAND_DISPLAY')
  may_load_mesa = (backend.lower() in HEADLESS_BACKENDS
                   or backend.lower() in WINDOWED_BACKENDS and display)
  deepbind = getattr(os, 'RTLD_DEEPBIND', 0)  # glibc only; triton ships for Linux only
  if not may_load_mesa or not deepbind:
    return False
  spec = importlib.util.find_spec('triton')
  if spec is None or not spec.submodule_search_locations:
    return False
  path = os.path.join(spec.submodule_search_locations[0], _LIBRARY)
  if not os.path.exists(path):
    return False
  _loaded.append(ctypes.CDLL(path, mode=os.RTLD_NOW | os.RTLD_LOCAL | deepbind))
  return True
