"""The machine that ran a training or a report: its CPU, and the vector extension torch's
kernels use there. They set a step's wall time and how float32 sums round, so a run's wall
times compare, and its numbers repeat exactly, only on the CPU that made them."""

import os
import platform

import torch


def cpu(cpuinfo='/proc/cpuinfo'):
  """'MODEL, torch kernels EXTENSION': the CPU's model name ('model name' of `cpuinfo`, else
  the platform's) and torch's vector extension (DEFAULT, AVX2, AVX512, …)."""
  model = platform.processor() or platform.machine()
  if os.path.exists(cpuinfo):
    with open(cpuinfo) as f:
      names = [line.split(':', 1)[1].strip() for line in f if line.startswith('model name')]
    model = names[0] if names else model
  return f'{model}, torch kernels {torch.backends.cpu.get_cpu_capability()}'
