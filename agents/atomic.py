"""Atomic file writes: a killed process leaves either the old file or the new one, whole."""

import os
import tempfile


def write_atomically(path, write):
  """Calls `write(tmp)` on a temporary file beside `path`, then renames it over `path`."""
  folder = os.path.dirname(os.path.abspath(path))
  os.makedirs(folder, exist_ok=True)
  handle, tmp = tempfile.mkstemp(dir=folder, prefix=os.path.basename(path) + '-', suffix='.tmp')
  os.close(handle)
  try:
    write(tmp)
    os.replace(tmp, path)
  except BaseException:
    os.unlink(tmp)
    raise
