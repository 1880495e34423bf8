"""agents.malloc: freed tensor memory is reused instead of page-faulted in again."""

import os
import platform
import subprocess
import sys

import pytest

from agents import malloc

# Allocates and frees tensors of 200 KB to 2 MB, as an update does, and prints the page
# faults of the repeats.
CHURN = '''
import resource, sys, torch
from agents import malloc
if sys.argv[1] == 'keep':
  assert malloc.keep_freed_memory()
def churn():
  for n in (50_000, 120_000, 300_000, 80_000, 500_000):
    [torch.ones(n) for _ in range(4)]
churn()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(50):
  churn()
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
'''


def page_faults(mode):
  root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
  out = subprocess.run([sys.executable, '-c', CHURN, mode], capture_output=True, text=True,
                       check=True, cwd=root, env={**os.environ, 'PYTHONPATH': root})
  return int(out.stdout.split()[-1])


GLIBC = platform.libc_ver()[0] == 'glibc'


@pytest.mark.skipif(not GLIBC, reason='glibc only')
def test_keeping_freed_memory_removes_the_page_faults_of_reallocation():
  default, kept = page_faults('default'), page_faults('keep')
  assert kept < 0.1 * default, (kept, default)


def test_keep_freed_memory_reports_whether_it_applied():
  assert malloc.keep_freed_memory() is GLIBC
