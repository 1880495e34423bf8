"""agents.learner.malloc: freed tensor memory is reused instead of page-faulted in again."""

import os
import platform
import subprocess
import sys

import pytest

# Allocates and frees tensors of 200 KB to 2 MB, as an update does, and prints whether the
# setting applied and the page faults of the repeats.
CHURN = '''
import resource, sys, torch
from agents.learner import malloc
applied = malloc.keep_freed_memory() if sys.argv[1] == 'keep' else None
def churn():
  for n in (50_000, 120_000, 300_000, 80_000, 500_000):
    [torch.ones(n) for _ in range(4)]
churn()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(50):
  churn()
print(applied, resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
'''
GLIBC = platform.libc_ver()[0] == 'glibc'


def churn(mode):
  """(whether keep_freed_memory applied, page faults) of CHURN in a fresh process whose
  malloc has glibc's defaults: no MALLOC_* or GLIBC_TUNABLES settings, nothing preloaded."""
  root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
  env = {k: v for k, v in os.environ.items()
         if not k.startswith('MALLOC_') and k not in ('GLIBC_TUNABLES', 'LD_PRELOAD')}
  out = subprocess.run([sys.executable, '-c', CHURN, mode], capture_output=True, text=True,
                       check=True, cwd=root, env={**env, 'PYTHONPATH': root})
  applied, faults = out.stdout.split()[-2:]
  return applied, int(faults)


@pytest.mark.skipif(not GLIBC, reason='glibc only')
def test_keeping_freed_memory_removes_the_page_faults_of_reallocation():
  (_, default), (applied, kept) = churn('default'), churn('keep')
  assert applied == 'True'
  assert kept < 0.1 * default, (kept, default)


@pytest.mark.skipif(GLIBC, reason='for C libraries without mallopt')
def test_keep_freed_memory_reports_that_it_did_not_apply():
  assert churn('keep')[0] == 'False'
