"""The actor's half of the update in a second process gives the inline update's numbers."""

import os
import signal
import threading
import time
from unittest import mock

import pytest
import torch
from test_sac import ACT, MIRROR, OBS, batch

from agents.learner import sac
from agents.learner.actor_worker import ActorWorker, Updates
from agents.learner.sac import SAC, Config


def trained(config, target_in=None, updates=4):
  """Parameters, α and the last update's numbers after `updates` updates from seed 0: by
  `SAC.update` (`target_in` None), or by `Updates` with a worker and the TD target computed in
  the 'worker' or 'here'. Also how many targets were computed here."""
  torch.manual_seed(0)
  agent = SAC(OBS, ACT, config, mirror=MIRROR)
  here = []
  td_target = sac.td_target
  with mock.patch.object(sac, 'td_target', lambda *args: here.append(1) or td_target(*args)):
    return _trained(agent, target_in, updates) + (len(here),)


def _trained(agent, target_in, updates):
  torch.manual_seed(1)
  if not target_in:
    for i in range(updates):
      metrics = agent.update(*batch(seed=i))
    return agent.params.data.clone(), agent.log_alpha.clone(), metrics
  runner = Updates(agent, ActorWorker(agent))
  pid = runner.worker._process.process.pid  # pylint: disable=protected-access
  try:
    runner.prepare(*batch(seed=0))
    for i in range(updates):
      if target_in == 'here':  # the worker is held until this side has claimed the target
        os.kill(pid, signal.SIGSTOP)
        threading.Timer(0.2, os.kill, (pid, signal.SIGCONT)).start()
      runner.start()
      if target_in == 'worker':  # the worker claims the target meanwhile
        claim = runner.worker._process.claim  # pylint: disable=protected-access
        deadline = time.time() + 30
        while claim.get_value() and time.time() < deadline:
          time.sleep(0.001)
      # The next batch is staged while this update is in flight, as the trainer does.
      metrics = runner.finish(meanwhile=(
          lambda i=i: runner.prepare(*batch(seed=i + 1))) if i + 1 < updates else None)
  finally:
    runner.close()
  return agent.params.data.clone(), agent.log_alpha.clone(), metrics


@pytest.mark.parametrize('target_in', ['worker', 'here'])
@pytest.mark.parametrize('config', [
    Config(batch_size=32),
    Config(batch_size=32, autotune=True, symmetry_loss_weight=0.15, critic_layer_norm=True),
], ids=['plain', 'tuned_mirror_norm'])
def test_updates_with_a_worker_equal_inline_updates_bit_for_bit(config, target_in):
  inline, split = trained(config), trained(config, target_in)
  assert torch.equal(inline[0], split[0])
  assert torch.equal(inline[1], split[1])
  for key, value in inline[2].items():
    assert torch.equal(value, split[2][key]), key
  assert split[3] == (4 if target_in == 'here' else 0)


@pytest.fixture
def agent_with_worker():
  """`Updates` of a fresh agent, with a worker."""
  agent = SAC(OBS, ACT, Config(batch_size=32))
  runner = Updates(agent, ActorWorker(agent))
  yield runner
  runner.close()


def test_an_error_in_the_worker_is_raised_with_its_traceback(agent_with_worker):
  agent_with_worker.agent.symmetry_loss_weight = 0.1  # without mirror permutations: fails there
  with pytest.raises(RuntimeError, match='(?s)actor worker failed.*TypeError'):
    agent_with_worker.update(*batch())
  agent_with_worker.agent.symmetry_loss_weight = 0.0
  with pytest.raises(RuntimeError, match='(?s)actor worker failed.*TypeError'):  # stays failed
    agent_with_worker.update(*batch())


def test_a_dead_worker_is_reported(agent_with_worker):
  agent_with_worker.worker._process.process.kill()  # pylint: disable=protected-access
  agent_with_worker.worker._process.process.join()  # pylint: disable=protected-access
  with pytest.raises(RuntimeError, match='actor worker died'):
    agent_with_worker.update(*batch())
  with pytest.raises(RuntimeError, match='actor worker died'):  # and says so again
    agent_with_worker.update(*batch())


def test_a_failure_here_leaves_the_worker_ready_for_the_next_update(agent_with_worker):
  obs, action, reward, next_obs, discount = batch()
  with pytest.raises(RuntimeError):  # actions of the wrong width fail in the critics, here
    agent_with_worker.update(obs, torch.zeros(32, ACT + 1), reward, next_obs, discount)
  metrics = agent_with_worker.update(obs, action, reward, next_obs, discount)
  assert all(torch.isfinite(value) for value in metrics.values())


def test_a_failure_in_a_target_claimed_here_leaves_the_worker_ready(agent_with_worker):
  worker = agent_with_worker.worker
  pid = worker._process.process.pid  # pylint: disable=protected-access
  obs, _, reward, next_obs, discount = batch()
  noise = torch.zeros(32, ACT)
  worker.stage(obs, noise, reward, next_obs, discount, noise)
  os.kill(pid, signal.SIGSTOP)  # so that this side claims the target
  try:
    worker.start(0.2, 0.0)

    def fail():
      raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
      worker.target(fail)
  finally:
    os.kill(pid, signal.SIGCONT)
  worker.abandon()  # takes the worker's one release, and does not wait for a second
  metrics = agent_with_worker.update(*batch())
  assert all(torch.isfinite(value) for value in metrics.values())


def test_calls_out_of_order_and_mismatched_batches_are_refused(agent_with_worker):
  worker = agent_with_worker.worker
  with pytest.raises(RuntimeError, match='without a start'):
    worker.target(lambda: None)
  obs, _, reward, next_obs, discount = batch()
  noise = torch.zeros(32, ACT)
  with pytest.raises(ValueError, match='batch 32'):
    worker.stage(torch.zeros(33, OBS), torch.zeros(33, ACT), reward, next_obs, discount, noise)
  with pytest.raises(ValueError, match='batch 32'):
    worker.stage(obs, noise, reward[:31], next_obs, discount, noise)
  with pytest.raises(ValueError, match='batch 32'):  # widths that only add up
    worker.stage(torch.zeros(32, OBS + 1), torch.zeros(32, ACT - 1), reward, next_obs,
                 discount, noise)
  with pytest.raises(ValueError, match='batch 32'):
    worker.stage(*(value[:0] for value in (obs, noise, reward, next_obs, discount, noise)))
  with pytest.raises(RuntimeError, match='without stage'):
    worker.start(0.2, 0.0)
  worker.stage(obs, noise, reward, next_obs, discount, noise)
  with pytest.raises(RuntimeError, match='twice'):
    worker.stage(obs, noise, reward, next_obs, discount, noise)
  worker.start(0.2, 0.0)
  worker.stage(obs, noise, reward, next_obs, discount, noise)  # the next job, while this runs
  with pytest.raises(RuntimeError, match='in flight'):
    worker.start(0.2, 0.0)
  with pytest.raises(RuntimeError, match='before target'):
    worker.result()
  assert worker.target(lambda: torch.zeros(32)).shape == (32,)
  loss, log_prob = worker.result()
  assert torch.isfinite(loss) and log_prob.shape == (32,)
  worker.start(0.2, 0.0)
  worker.target(lambda: torch.zeros(32))
  worker.result()
  with pytest.raises(RuntimeError, match='finish\\(\\) without'):
    agent_with_worker.finish()
  with pytest.raises(RuntimeError, match='without prepare'):
    agent_with_worker.start()
  agent_with_worker.prepare(*batch())
  with pytest.raises(RuntimeError, match='twice'):
    agent_with_worker.prepare(*batch())
  agent_with_worker.start()
  agent_with_worker.prepare(*batch())
  with pytest.raises(RuntimeError, match='in flight'):
    agent_with_worker.start()


def test_a_worker_that_cannot_start_raises_its_error_here():
  agent = SAC(OBS, ACT, Config(batch_size=32))
  agent.obs_size = 15  # the worker's networks would not match the shared parameters
  with pytest.raises(RuntimeError,
                     match='(?s)actor worker failed.*ValueError: [0-9]+ values for [0-9]+ param'):
    ActorWorker(agent)


def test_close_ends_the_process():
  agent = SAC(OBS, ACT, Config(batch_size=32))
  worker = ActorWorker(agent)
  Updates(agent, worker).update(*batch())
  worker.close()
  assert not worker._process.process.is_alive()  # pylint: disable=protected-access
