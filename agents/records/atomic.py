"""Atomic file writes: a killed process leaves either the old file or the new one, whole."""

import json
import os
import tempfile


def write_atomically(path, write):
  """Calls `write(tmp)` on a temporary file beside `path`, then renames it over `path`."""
  folder = os.path.dirname(os.path.abspath(path))
  os.makedirs(folder, exist_ok=True)
  handle, tmp = tempfile.mkstemp(dir=folder, prefix=os.path.basename(path) + '-', suffix='.tmp')
  os.close(handle)
  umask = os.umask(0)
  os.umask(umask)
  try:
    write(tmp)
    os.chmod(tmp, 0o666 & ~umask)  # as open() would create it, not mkstemp's 0600
    os.replace(tmp, path)
  except BaseException:
    os.unlink(tmp)
    raise


def write_json(path, value):
  """`value` as indented JSON at `path`, atomically."""
  def write(tmp):
    with open(tmp, 'w') as f:
      json.dump(value, f, indent=2)
  write_atomically(path, write)
