"""SAC updates run beside the environment step, and half of each in a second process.

`Updates` runs `SAC.update`'s functions in three calls, `prepare` / `start` / `finish`, so that
the trainer can step the environment and draw the next batch while an update is in flight.
SAC's simultaneous update (Haarnoja et al., 2018, Alg. 1) takes the critics' and the actor's
gradients at the same parameters, so they are independent. With an `ActorWorker`, `prepare`
hands the batch and its noise to the worker (`stage`, possibly while the job before runs) and
`start` starts it there: the worker computes the TD target (`sac.td_target`) and then the
actor's gradients (`sac.actor_gradients`), on one copy of the parameters and gradients in
shared memory. `finish` computes the critics' gradients from the target as soon as it is in.
If the worker has not begun the target when `finish` asks for it (a caller with nothing to do
in between), the caller computes it and the worker goes straight to the actor: a job's `claim`
semaphore goes to whichever side tries first. The numbers are those of `SAC.update`, bit for
bit (`tests/test_actor_worker.py`); the work is only spread over two cores.

Hand-offs are POSIX semaphores, tried in a spin before blocking: a try costs a small fraction
of a pipe's round trip (BUILD_NOTES, *the update on both cores*). A side
that has waited `SPIN_S` blocks, so the worker sleeps while the trainer evaluates or writes a
checkpoint.
"""

import dataclasses
import os
import time
import traceback
from typing import Optional

import torch
import torch.multiprocessing

from agents.learner import malloc, sac
from agents.learner.sac import SAC

SPIN_S = 2e-3          # how long a waiting side spins before it blocks, s
POLL_S = 0.1           # a blocked side checks that the other one lives this often, s
_FAILED = 1            # the worker's status once a job or its start-up failed (0 before)


class Updates:
  """`agent`'s updates in three steps, with the TD target and the actor's gradients in
  `worker` (an `ActorWorker`) when given, else here."""

  def __init__(self, agent, worker=None):
    if worker is not None and not agent.SPLIT_UPDATE:
      raise ValueError(f'{type(agent).__name__} runs in one process: no actor worker')
    self.agent, self.worker = agent, worker
    self._prepared = None  # the batch, noise and ω_s of a prepared update
    self._pending = None   # ... and α, once started

  @torch.no_grad()
  def prepare(self, obs, action, reward, next_obs, discount):
    """Readies an update on a batch: draws its noise (`sac.draw_noise`) and hands batch and
    noise to the worker. It reads no parameter, so it may run while the update before is in
    flight. The update's ω_s (`agent.symmetry_loss_weight`) is fixed here, its α at `start`."""
    if self._prepared is not None:
      raise RuntimeError('prepare() twice without start()')
    omega_s = self.agent.symmetry_loss_weight
    noise, next_noise = sac.draw_noise(self.agent, len(obs), omega_s)
    if self.worker is not None:
      self.worker.stage(obs, noise, reward, next_obs, discount, next_noise)
    self._prepared = (obs, action, reward, next_obs, discount, noise, next_noise, omega_s)

  def start(self):
    """Starts the prepared update at the current α: with a worker, the TD target and then the
    actor's gradients begin there. What the caller does before `finish` overlaps them."""
    if self._pending is not None:
      raise RuntimeError('start() while an update is in flight')
    if self._prepared is None:
      raise RuntimeError('start() without prepare()')
    *inputs, omega_s = self._prepared
    self._prepared, alpha = None, float(self.agent.alpha)
    if self.worker is not None:
      self.worker.start(alpha, omega_s)
    self._pending = (*inputs, alpha, omega_s)

  @torch.no_grad()
  def finish(self, meanwhile=None):
    """Ends the update in flight with `SAC.step`; returns its metrics.

    `meanwhile()`, if given, runs once the critics' gradients are in, while the worker
    finishes the actor's (without a worker, once both are in): work for the caller that must
    not touch the parameters, such as drawing the next batch. If it raises, the update in
    flight is dropped, and an update it prepared stays prepared.
    """
    if self._pending is None:
      raise RuntimeError('finish() without a start()')
    obs, action, reward, next_obs, discount, noise, next_noise, alpha, omega_s = self._pending
    self._pending = None
    agent, worker = self.agent, self.worker
    if worker is None:
      gradients = agent.gradients(obs, action, reward, next_obs, discount, noise, next_noise,
                                  alpha, omega_s)
      if meanwhile is not None:
        meanwhile()
      return agent.step(*gradients)
    try:
      target = worker.target(lambda: sac.td_target(agent, reward, next_obs, discount,
                                                   next_noise, alpha))
      critic_loss, q = sac.critic_gradients(agent, obs, action, target)
      if meanwhile is not None:
        meanwhile()
    except BaseException:
      worker.abandon()  # so that the next update starts afresh
      raise
    actor_loss, log_prob = worker.result()
    return agent.step(critic_loss, actor_loss, q, log_prob)

  def update(self, obs, action, reward, next_obs, discount):
    """`prepare`, `start`, then `finish`: the numbers of `SAC.update`."""
    self.prepare(obs, action, reward, next_obs, discount)
    self.start()
    return self.finish()

  def close(self):
    """Ends the worker's process, if any."""
    if self.worker is not None:
      self.worker.close()


class ActorWorker:
  """A process that computes `td_target` and `actor_gradients` for `agent`'s updates.

  Moves `agent`'s flat parameters, gradients and target parameters to shared memory. `Updates`
  drives it; `close()` ends the process. An exception there is raised here, as a RuntimeError
  carrying its traceback.
  """

  def __init__(self, agent):
    self._shared = _SharedJobs(agent.config.batch_size, agent.obs_size, agent.action_size)
    self._process = _Process(agent, self._shared)
    self._job = None       # the job in flight, a `_Job`
    self._staged = 0       # rows of the staged job; 0 when none
    self._slot = 0         # where the next job is staged
    try:
      self._take()         # the worker is ready
    except BaseException:
      self._process.stop()
      raise

  def stage(self, obs, noise, reward, next_obs, discount, next_noise):
    """Copies the inputs of the next job there; allowed while a job is in flight."""
    self._process.raise_failure()
    if self._staged:
      raise RuntimeError('stage() twice without start()')
    self._staged = self._shared.write(self._slot, obs=obs, noise=noise, reward=reward,
                                      next_obs=next_obs, discount=discount,
                                      next_noise=next_noise)

  def start(self, alpha, symmetry_loss_weight):
    """Starts the staged job: `td_target(reward, next_obs, discount, next_noise, alpha)`, then
    `actor_gradients(obs, noise, alpha, symmetry_loss_weight)`, there."""
    self._process.raise_failure()
    if self._job is not None:
      raise RuntimeError('start() while a job is in flight')
    if not self._staged:
      raise RuntimeError('start() without stage()')
    self._shared.inputs.numpy()[:] = self._staged, alpha, symmetry_loss_weight, self._slot
    self._job, self._staged, self._slot = _Job(self._staged), 0, 1 - self._slot
    self._process.claim.release()
    self._process.go.release()

  def target(self, compute_here):
    """The TD target (rows,) of the job in flight: the worker's once it is in, or
    `compute_here()` if the worker has not begun it."""
    job = self._job
    if job is None:
      raise RuntimeError('target() without a start()')
    if job.target is None:
      if self._process.claim.acquire(False):
        job.target_here = True
        job.target = compute_here()
      else:
        self._take()
        job.target = self._shared.outputs['target'][:job.rows].clone()
    return job.target

  def result(self):
    """(actor loss, log π(ã|s)) of the job in flight, once the actor's gradients are in."""
    if self._job is None or self._job.target is None:
      raise RuntimeError('result() before target()')
    self._take()
    rows, self._job = self._job.rows, None
    outputs = self._shared.outputs
    return outputs['actor_loss'][0].clone(), outputs['log_prob'][:rows].clone()

  def abandon(self):
    """Waits out the job in flight, if any, and drops it: for a caller whose own part failed."""
    job, self._job = self._job, None
    if job is None:
      return
    # The worker releases `done` twice when it computes the target, once when it does not.
    claimed = job.target is not None or job.target_here or self._process.claim.acquire(False)
    for _ in range(1 if claimed else 2):
      self._take()

  def close(self):
    """Ends the process (a job in flight is dropped)."""
    self._process.stop()

  def _take(self):
    """Takes one release of `done`; a failure drops the job in flight."""
    try:
      self._process.take()
    except RuntimeError:
      self._job = None
      raise


@dataclasses.dataclass
class _Job:
  """A job in flight: its rows, its TD target once taken, and whether this side claimed it."""
  rows: int
  target: Optional[torch.Tensor] = None
  target_here: bool = False


class _Process:
  """The worker process of an `ActorWorker`, its semaphores, and its failure, once it failed.

  Before the process starts, the agent's flat parameters, gradients and target parameters move
  to shared memory, in place, so that both sides work on one copy. `go` starts a job; `claim`
  is the right to compute its target; `done` is released when the worker's target is in and
  when the actor's gradients are.
  """

  def __init__(self, agent, shared):
    for tensor in (agent.params.data, agent.params.grad, agent.target_params.data):
      tensor.share_memory_()  # in place: the networks' views follow
    self.shared = shared
    self.status = torch.zeros(1, dtype=torch.int64).share_memory_()
    context = torch.multiprocessing.get_context('spawn')
    self.go, self.claim, self.done = (context.Semaphore(0) for _ in range(3))
    self.errors, child = context.Pipe(duplex=False)
    self.process = context.Process(target=_serve, daemon=True, args=(
        self.go, self.claim, self.done, child, agent.params.data, agent.params.grad,
        agent.target_params.data, shared, self.status, agent.obs_size, agent.action_size,
        agent.config, agent.mirror, torch.get_num_threads(), os.getpid()))
    self.process.start()
    child.close()
    self.failure = None  # the worker's traceback, once it failed

  def raise_failure(self):
    if self.failure is not None:
      raise RuntimeError(self.failure)

  def take(self):
    """Takes one release of `done`; raises, and stays failed, if the worker failed or died."""
    if self.failure is None:
      try:
        _wait(self.done, self.process.is_alive, 'the actor worker died')
      except RuntimeError as e:
        self.failure = str(e)
      else:
        if int(self.status) == _FAILED:
          self.failure = f'the actor worker failed:\n{self.errors.recv()}'
    self.raise_failure()

  def stop(self):
    """Ends the process (a job in flight is dropped)."""
    if self.process.is_alive():
      self.shared.inputs[0] = 0  # zero rows: stop
      self.go.release()
      self.process.join(timeout=10)
    if self.process.is_alive():
      self.process.kill()
    self.errors.close()


class _SharedJobs:
  """The shared memory of a worker's jobs, and its layout.

  A job's inputs are the columns of one tensor, written by one `cat` (one copy, not six). There
  are two slots: the next job is staged in one while the worker reads the other. `inputs` holds
  the job's rows, α, ω_s and slot; `outputs` the worker's results.
  """

  FIELDS = ('obs', 'noise', 'reward', 'next_obs', 'discount', 'next_noise')  # the columns

  def __init__(self, batch, obs_size, action_size):
    self.widths = obs_size, action_size, 1, obs_size, 1, action_size  # of each of FIELDS
    self.jobs = torch.zeros(2, batch, sum(self.widths)).share_memory_()
    self.outputs = {name: torch.zeros(shape).share_memory_() for name, shape in (
        ('target', (batch,)), ('actor_loss', (1,)), ('log_prob', (batch,)))}
    self.inputs = torch.zeros(4, dtype=torch.float64).share_memory_()  # rows, α, ω_s, slot

  def write(self, slot, **given):
    """Copies one job's `FIELDS` (reward and discount (rows,), the others (rows, width)) into
    `slot`; returns its rows."""
    given = dict(given, reward=given['reward'][:, None], discount=given['discount'][:, None])
    inputs = [given[name] for name in self.FIELDS]
    rows, capacity = len(inputs[0]), self.jobs.shape[1]
    shapes = [tuple(value.shape) for value in inputs]
    if not 0 < rows <= capacity or shapes != [(rows, width) for width in self.widths]:
      raise ValueError(f'inputs of shapes {shapes} ({", ".join(self.FIELDS)}) for a worker '
                       f'of batch {capacity}')
    torch.cat(inputs, dim=1, out=self.jobs[slot, :rows])
    return rows

  def read(self, slot, rows):
    """{field: (rows, width) view} of the job in `slot`, and the `outputs`' first rows."""
    part = {name: value[:rows] for name, value in self.outputs.items()}
    part.update(zip(self.FIELDS, self.jobs[slot, :rows].split(self.widths, dim=1)))
    return part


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


def _serve(go, claim, done, errors, data, grad, target_data, shared, status, obs_size,
           action_size, config, mirror, threads, parent):
  """The worker process: one job per release of `go`, until a job of zero rows. A failure is
  reported by `status`, then `done`, then its traceback on `errors` (which may block)."""
  torch.set_num_threads(threads)  # as the trainer's, for the same matrix products
  malloc.keep_freed_memory()
  try:
    agent = SAC(obs_size, action_size, config, mirror)
    agent.params.adopt(data, grad)
    agent.target_params.adopt(target_data, agent.target_params.grad)
  except Exception:  # pylint: disable=broad-except
    status[0] = _FAILED
    done.release()
    errors.send(traceback.format_exc())
    return
  done.release()  # ready
  while True:
    try:
      _wait(go, lambda: os.getppid() == parent, 'the trainer died')
    except RuntimeError:
      return
    rows, alpha, symmetry_loss_weight, slot = shared.inputs.tolist()
    rows = int(rows)
    if not rows:
      return
    part = shared.read(int(slot), rows)
    releases = 2 if claim.acquire(False) else 1  # the target is this side's when claimed
    released = 0
    try:
      if releases == 2:
        part['target'][:] = sac.td_target(agent, part['reward'][:, 0], part['next_obs'],
                                          part['discount'][:, 0], part['next_noise'], alpha)
        done.release()
        released += 1
      loss, log_prob = sac.actor_gradients(agent, part['obs'], part['noise'], alpha,
                                           symmetry_loss_weight)
      part['actor_loss'][0] = loss
      part['log_prob'][:] = log_prob
    except Exception:  # pylint: disable=broad-except
      status[0] = _FAILED
      for _ in range(releases - released):
        done.release()
      errors.send(traceback.format_exc())
      return
    done.release()
