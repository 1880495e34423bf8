"""glibc's malloc, told to keep the memory that tensors free.

By default glibc serves large blocks (from 128 KiB, a threshold it moves as it goes) with
their own `mmap` and hands them back to the OS when freed, and trims the free top of its
heap. The next tensor of that size then page-faults its memory in again, page by page. A SAC
update allocates and frees a few MB of activations, so in `agents.train` every step
page-faulted them in again (BUILD_NOTES, *page faults*). `keep_freed_memory()` fixes both
thresholds, so freed memory stays in the heap and is reused.
"""

import ctypes

M_TRIM_THRESHOLD = -1  # mallopt parameters, from glibc's <malloc.h>
M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD = 16 * 2**20  # bytes; blocks below this come from the heap (glibc's cap: 32 MiB)
TRIM_THRESHOLD = 256 * 2**20  # bytes of free heap top kept before any is returned to the OS


def keep_freed_memory():
  """Sets glibc's mmap and trim thresholds for this process.

  Returns True when both were set, False where the C library has no `mallopt` (e.g. macOS)
  or refused a setting.
  """
  try:
    mallopt = ctypes.CDLL(None).mallopt  # the C library this process already runs on
  except (OSError, AttributeError):
    return False
  mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
  results = [mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD), mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD)]
  return all(result == 1 for result in results)
