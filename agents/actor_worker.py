"""The actor's half of each SAC update, computed in a second process: `ActorWorker`.

SAC's simultaneous update (Haarnoja et al., 2018, Alg. 1) takes the critics' and the actor's
gradients at the same parameters, so the two are independent. With
`agent.actor_worker = ActorWorker(agent)`, `SAC.gradients` computes the critics' half in this
process while the worker computes `SAC.actor_gradients` in another, on one copy of the
parameters and gradients in shared memory; the batch and the noise travel there too. The
arithmetic is the one of the inline update (`tests/test_actor_worker.py` compares them bit for
bit); it only runs on two cores at once.

Hand-offs are POSIX semaphores, tried in a spin before blocking: a try is ~1 µs, where a pipe's
round trip costs ~76 µs on these machines (BUILD_NOTES, session 4). A worker that has waited
`SPIN_S` blocks, so it sleeps while the trainer evaluates or writes a checkpoint.
"""

import os
import time
import traceback

import torch
import torch.multiprocessing

from agents import malloc
from agents.sac import SAC

SPIN_S = 2e-3          # how long a waiting side spins before it blocks, s
POLL_S = 0.1           # a blocked side checks that the other one lives this often, s
_OK, _FAILED = 0, 1    # the worker's status after an update


class ActorWorker:
  """A process that computes `agent.actor_gradients` for `agent`'s updates.

  Moves `agent`'s flat parameters and gradients to shared memory. Attach it as
  `agent.actor_worker`; `close()` ends the process. An exception there is raised here, as a
  RuntimeError carrying its traceback.
  """

  def __init__(self, agent):
    agent.params.data.share_memory_()  # in place: the networks' views follow
    agent.params.grad.share_memory_()
    batch = agent.config.batch_size
    self._obs = torch.zeros(batch, agent.obs_size).share_memory_()
    self._noise = torch.zeros(batch, agent.action_size).share_memory_()
    self._inputs = torch.zeros(3, dtype=torch.float64).share_memory_()  # rows, α, ω_s
    self._actor_loss = torch.zeros(1).share_memory_()
    self._log_prob = torch.zeros(batch).share_memory_()
    self._status = torch.zeros(1, dtype=torch.int64).share_memory_()
    context = torch.multiprocessing.get_context('spawn')
    self._go, self._done = context.Semaphore(0), context.Semaphore(0)
    self._errors, child = context.Pipe(duplex=False)
    self._process = context.Process(target=_serve, daemon=True, args=(
        self._go, self._done, child, agent.params.data, agent.params.grad, self._obs,
        self._noise, self._inputs, self._actor_loss, self._log_prob, self._status,
        agent.obs_size, agent.action_size, agent.config, agent.mirror, os.getpid()))
    self._process.start()
    child.close()
    self._rows = 0  # of the update in flight; 0 when none

  def start(self, obs, noise, alpha, symmetry_loss_weight):
    """Starts `actor_gradients(obs, noise, alpha)` with ω_s = `symmetry_loss_weight` there."""
    if self._rows:
      raise RuntimeError('start() while an update is in flight')
    rows = len(obs)
    if rows > len(self._obs) or len(noise) != rows:
      raise ValueError(f'{rows} observations and {len(noise)} noise rows for a worker of '
                       f'batch {len(self._obs)}')
    self._obs[:rows] = obs
    self._noise[:rows] = noise
    self._inputs.copy_(torch.tensor([rows, alpha, symmetry_loss_weight], dtype=torch.float64))
    self._rows = rows
    self._go.release()

  def result(self):
    """(actor loss, log π(ã|s)) of the update in flight, once the actor's gradients are in."""
    if not self._rows:
      raise RuntimeError('result() without a start()')
    rows, self._rows = self._rows, 0
    _wait(self._done, self._process.is_alive, 'the actor worker died')
    if int(self._status) == _FAILED:
      raise RuntimeError(f'the actor worker failed:\n{self._errors.recv()}')
    return self._actor_loss[0].clone(), self._log_prob[:rows].clone()

  def close(self):
    if self._process.is_alive():
      self._inputs[0] = 0  # zero rows: stop
      self._go.release()
      self._process.join(timeout=10)
    if self._process.is_alive():
      self._process.kill()
    self._errors.close()


def _wait(semaphore, alive, died_message):
  """Acquires `semaphore`: spins for up to SPIN_S, then blocks, raising if `alive()` fails."""
  deadline = time.perf_counter() + SPIN_S
  while not semaphore.acquire(False):
    if time.perf_counter() > deadline:
      while not semaphore.acquire(timeout=POLL_S):
        if not alive():
          raise RuntimeError(died_message)
      return
    os.sched_yield()  # lets a process that shares this core (a collector) run


def _serve(go, done, errors, data, grad, obs, noise, inputs, actor_loss, log_prob, status,
           obs_size, action_size, config, mirror, parent):
  """The worker process: one `actor_gradients` per release of `go`, until zero rows."""
  torch.set_num_threads(1)
  malloc.keep_freed_memory()
  agent = SAC(obs_size, action_size, config, mirror)
  agent.params.adopt(data, grad)
  while True:
    try:
      _wait(go, lambda: os.getppid() == parent, 'the trainer died')
    except RuntimeError:
      return
    rows, alpha, symmetry_loss_weight = inputs.tolist()
    rows = int(rows)
    if not rows:
      return
    try:
      agent.symmetry_loss_weight = symmetry_loss_weight
      loss, log_prob_pi = agent.actor_gradients(obs[:rows], noise[:rows], alpha)
      actor_loss[0] = loss
      log_prob[:rows] = log_prob_pi
      status[0] = _OK
    except Exception:  # pylint: disable=broad-except
      errors.send(traceback.format_exc())
      status[0] = _FAILED
      done.release()
      return
    done.release()
