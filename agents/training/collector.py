"""The environment side of training: steps the `train` task with a copy of the actor.

A `Collector` owns the environment, its own copy of the actor (in numpy: `ActorCopy`), and
the random stream of the exploration noise. Each `request(explore_uniformly,
actor_parameters)` copies the learner's actor parameters and takes one control step;
`result()` returns the packed transition (obs, action, reward with f_sym, next_obs, discount,
last). The trainer requests step t + 1 after `Updates.start` of update t and before
`Updates.finish`, so the action of step t + 1 comes from the actor after update t − 1.

`CollectorProcess` runs the same `Collector` in a second process, so that the environment
step and the learner's update overlap on two cores. Both give the same transitions for the
same seed: the choice is about speed only. With the trainer's actor worker (its default) the
inline collector is the faster on 2 cores: three busy processes share them badly (BUILD_NOTES).
"""

import multiprocessing
import pickle
import traceback

import numpy as np
import torch

import biped_suite
from agents.learner import malloc
from agents.learner.sac import LOG_STD_MAX, LOG_STD_MIN, Actor, f_sym_of
from agents.records import checkpoint
from biped_suite import observation, rewards, suite

OBS, ACT = biped_suite.OBSERVATION_SIZE, biped_suite.ACTION_SIZE
# Layout of a packed transition: obs, action, reward, next_obs, discount, last.
TRANSITION_SIZE = OBS + ACT + 1 + OBS + 1 + 1
_OBS = slice(0, OBS)
_ACTION = slice(OBS, OBS + ACT)
_REWARD = OBS + ACT
_NEXT_OBS = slice(OBS + ACT + 1, 2 * OBS + ACT + 1)
_DISCOUNT = 2 * OBS + ACT + 1
_LAST = 2 * OBS + ACT + 2
_MIRROR = (np.asarray(observation.MIRROR_OBSERVATION_PERMUTATION),
           np.asarray(observation.MIRROR_ACTION_PERMUTATION))


class ActorCopy:
  """The actor's distribution in numpy, on a copy of the learner's flat actor parameters.

  For the one or two rows of an environment step, numpy's per-operation cost is a fraction of
  torch's (BUILD_NOTES, *the environment step's actor in numpy*).
  The layout is `Actor`'s: per layer, the weight (outputs, inputs), then the bias.
  """

  def __init__(self, hidden):
    self.parameters = np.zeros(Actor.parameter_count(OBS, ACT, hidden), np.float32)
    self._layers = []
    start = 0
    for inputs, outputs in Actor.layer_sizes(OBS, ACT, hidden):
      weight = self.parameters[start:start + inputs * outputs].reshape(outputs, inputs)
      start += inputs * outputs
      self._layers.append((weight.T, self.parameters[start:start + outputs]))
      start += outputs

  def distribution(self, obs):
    """(mean, log σ) of the pre-tanh Gaussian for (rows, OBS) float32 `obs`, as `Actor`."""
    x = obs
    for i, (weight, bias) in enumerate(self._layers):
      x = x @ weight + bias
      if i < len(self._layers) - 1:
        np.maximum(x, 0.0, out=x)
    return x[:, :ACT], np.clip(x[:, ACT:], LOG_STD_MIN, LOG_STD_MAX)


def unpack(transition):
  """(obs, action, reward, next_obs, discount, last) of a packed float32 transition; the
  arrays become tensors sharing its memory."""
  t = torch.from_numpy(transition)
  return (t[_OBS], t[_ACTION], float(t[_REWARD]), t[_NEXT_OBS], float(t[_DISCOUNT]),
          bool(t[_LAST]))


class Collector:
  """The `train` task, an actor copy and the exploration noise, stepped in this process."""

  def __init__(self, task_kwargs, seed, hidden, symmetry_reward):
    """Args:
      task_kwargs: keyword arguments of `suite.load('passive_biped', 'train', ...)`.
      seed: seeds the environment and the exploration noise.
      hidden: units in each hidden layer of the actor.
      symmetry_reward: add support_scale(ω_v)·ω_s·f_sym (Eq. 7) to each reward.
    """
    self._env = suite.load('passive_biped', 'train', task_kwargs=dict(random=seed, **task_kwargs))
    self._normalise = self._env.task.normalise  # the task's 1/(1+ω_v), so that f_sym shares it
    self._symmetry_reward = symmetry_reward
    self._omega_s = 0.0
    self._actor = ActorCopy(hidden)
    self._parameters = torch.from_numpy(self._actor.parameters)
    self._noise = torch.Generator().manual_seed(seed)
    self._obs = None
    self._result = None

  @property
  def actor_size(self):
    return self._parameters.numel()

  def set_phase(self, phase):
    """Switches the task to curriculum `phase` (weights and ω_v range)."""
    self._env.task.set_phase(phase)
    self._omega_s = phase.weights.omega_s

  def reset(self):
    """Starts an episode."""
    time_step = self._env.reset()
    self._obs = biped_suite.flatten(time_step.observation).astype(np.float32)

  def request(self, explore_uniformly, actor_parameters):
    """Takes one control step: a uniform random action, or one sampled from the actor with
    `actor_parameters` (the learner's flat actor parameters, copied)."""
    self._result = self._step(explore_uniformly, actor_parameters)

  def result(self):
    """The packed transition of the last request (float32, `TRANSITION_SIZE`)."""
    result, self._result = self._result, None
    if result is None:
      raise RuntimeError('result() without a request()')
    return result

  def _step(self, explore_uniformly, actor_parameters):
    if self._obs is None:
      raise RuntimeError('request() before reset()')
    obs = self._obs
    symmetric = self._symmetry_reward and self._omega_s
    if symmetric or not explore_uniformly:  # one actor pass for the action and f_sym
      self._parameters.copy_(actor_parameters)
      mean, log_std = self._actor.distribution(np.stack([obs, obs[_MIRROR[0]]]) if symmetric
                                               else obs[None])
    if explore_uniformly:
      action = (torch.rand(ACT, generator=self._noise) * 2 - 1).numpy()
    else:  # a = tanh(μ + σ·ε), ε ~ N(0, 1)
      noise = torch.randn(ACT, generator=self._noise).numpy()
      action = np.tanh(mean[0] + np.exp(log_std[0]) * noise)
    time_step = self._env.step(action)
    reward = time_step.reward
    if symmetric:
      reward += (rewards.support_scale(float(obs[biped_suite.OMEGA_V]), self._normalise) * self._omega_s
                 * float(f_sym_of(np.tanh(mean), _MIRROR[1])[0]))
    next_obs = biped_suite.flatten(time_step.observation).astype(np.float32)
    packed = np.concatenate([obs, action, [reward], next_obs,
                             [time_step.discount, time_step.last()]]).astype(np.float32)
    self._obs = next_obs
    return packed

  def state(self):
    """The random states a checkpoint needs to continue from the next episode."""
    return {'env_rng': checkpoint.numpy_rng_state(self._env.random_state),
            'noise_rng': self._noise.get_state()}

  def load_state(self, state):
    checkpoint.set_numpy_rng_state(self._env.random_state, state['env_rng'])
    if 'noise_rng' in state:  # checkpoints from before the collector keep the seed's stream
      self._noise.set_state(state['noise_rng'])

  def close(self):
    self._env.close()


_STEP_EXPLORE, _STEP_ACTOR = b'u', b'a'
_TRANSITION, _REPLY, _ERROR = b'T', b'R', b'E'


class CollectorProcess:
  """A `Collector` in a second process; the same methods, and `request` returns at once.

  The actor parameters travel through shared memory, transitions as raw bytes on a pipe.
  An exception in the process is raised here as a RuntimeError carrying its traceback.
  """

  def __init__(self, task_kwargs, seed, hidden, symmetry_reward):
    context = multiprocessing.get_context('spawn')
    self._shared = context.RawArray('f', Actor.parameter_count(OBS, ACT, hidden))
    self._parameters = torch.frombuffer(self._shared, dtype=torch.float32)
    self._pipe, child = context.Pipe()
    self._process = context.Process(
        target=_serve, args=(child, self._shared, task_kwargs, seed, hidden, symmetry_reward),
        daemon=True)
    self._process.start()
    child.close()
    self._pending = False
    self._call('ready')

  @property
  def actor_size(self):
    return self._parameters.numel()

  def set_phase(self, phase):
    self._call('set_phase', phase)

  def reset(self):
    self._call('reset')

  def request(self, explore_uniformly, actor_parameters):
    if self._pending:
      raise RuntimeError('request() while a step is in flight')
    self._parameters.copy_(actor_parameters)
    self._pipe.send_bytes(_STEP_EXPLORE if explore_uniformly else _STEP_ACTOR)
    self._pending = True

  def result(self):
    if not self._pending:
      raise RuntimeError('result() without a request()')
    self._pending = False
    kind, payload = self._receive()
    if kind != _TRANSITION:
      raise RuntimeError(f'collector process answered {kind!r} to a step')
    return np.frombuffer(payload, np.float32).copy()

  def state(self):
    return self._call('state')

  def load_state(self, state):
    self._call('load_state', state)

  def close(self):
    if self._process.is_alive():
      try:
        self._pipe.send_bytes(pickle.dumps(('close', ())))
      except (BrokenPipeError, OSError):
        pass
      self._process.join(timeout=10)
    if self._process.is_alive():
      self._process.kill()
    self._pipe.close()

  def _call(self, method, *args):
    if self._pending:
      raise RuntimeError(f'{method}() while a step is in flight')
    self._pipe.send_bytes(pickle.dumps((method, args)))
    kind, payload = self._receive()
    return pickle.loads(payload)

  def _receive(self):
    try:
      message = self._pipe.recv_bytes()
    except (EOFError, OSError):
      raise RuntimeError(f'the collector process died (exit code {self._process.exitcode})'
                         ) from None
    kind, payload = message[:1], message[1:]
    if kind == _ERROR:
      self._process.join(timeout=10)
      raise RuntimeError(f'the collector process failed:\n{payload.decode()}')
    return kind, payload


def _serve(pipe, shared, task_kwargs, seed, hidden, symmetry_reward):
  """The collector process: answers the parent's messages until 'close' or an error."""
  torch.set_num_threads(1)
  malloc.keep_freed_memory()
  try:
    parameters = torch.frombuffer(shared, dtype=torch.float32)
    collector = Collector(task_kwargs, seed, hidden, symmetry_reward)
    while True:
      message = pipe.recv_bytes()
      if message in (_STEP_EXPLORE, _STEP_ACTOR):
        collector.request(message == _STEP_EXPLORE, parameters)
        pipe.send_bytes(_TRANSITION + collector.result().tobytes())
        continue
      method, args = pickle.loads(message)
      if method == 'close':
        break
      answer = None if method == 'ready' else getattr(collector, method)(*args)
      pipe.send_bytes(_REPLY + pickle.dumps(answer))
    collector.close()
  except Exception:  # pylint: disable=broad-except
    pipe.send_bytes(_ERROR + traceback.format_exc().encode())
