"""Triton's LLVM kept apart from Mesa's, so that torch's compiler stack loads beside EGL.

With MUJOCO_GL=egl (or osmesa), importing dm_control loads Mesa's driver, which links a
system LLVM (`libLLVM-15.so` on Debian 12), into the process's global symbol scope. The CUDA
build of torch ships triton, whose `libtriton.so` holds its own, newer LLVM with exported
symbols. When torch first imports triton (`torch.optim.Adam` does, through `torch._dynamo`),
the dynamic linker binds libtriton's LLVM globals to Mesa's copies, and an LLVM static
initialiser in libtriton crashes on the foreign object (SIGSEGV in `llvm::DebugCounter`).
Loading triton with RTLD_DEEPBIND makes libtriton bind to its own definitions first, whichever
of the two is loaded first. Builds of torch without triton (the CPU wheels) need nothing.
"""

import importlib.util
import os
import sys


def load_triton():
  """Imports triton, if installed, with RTLD_DEEPBIND; returns whether it is loaded."""
  if 'triton' in sys.modules:
    return True
  deepbind = getattr(os, 'RTLD_DEEPBIND', 0)  # glibc only; triton ships for Linux only
  if not deepbind or importlib.util.find_spec('triton') is None:
    return False
  flags = sys.getdlopenflags()
  sys.setdlopenflags(flags | deepbind)
  try:
    import triton  # pylint: disable=import-outside-toplevel,unused-import
  finally:
    sys.setdlopenflags(flags)
  return True
