"""Soft actor-critic (Haarnoja et al., 2018) at the paper's sizes, in one file.

Actor: tanh-squashed Gaussian, two hidden layers of 100 units. Critics: twin Q networks of the
same size, fused into one batched network (one `baddbmm` per layer for both; optionally
layer-normalised), with Polyak-averaged targets. Fixed temperature α = 0.2 by default,
automatic tuning as an option.
The symmetry term of Eq. 7 is here too: `f_sym_of` for the reward the collector adds, and the
actor mirror loss of Yu et al. (2018) in `actor_gradients`.

Speed: at these sizes PyTorch's per-operation overhead (autograd, optimiser bookkeeping) costs
twice the arithmetic. So the update's functions write the backward pass out by hand (it is a
few matrix products per layer), and the learner keeps every parameter and gradient in one flat
tensor and runs Adam (torch's fused kernel) and the Polyak average on it in a few calls
(`agents.learner.flat_adam`).
`tests/test_sac.py` checks each gradient against autograd on the same batch and noise. An
update has three parts: the TD target, the critics' gradients from it, and the actor's;
`agents.learner.actor_worker.Updates` runs the first and last in a second process while the caller
steps the environment and readies the next batch.
"""

import copy
import dataclasses
import math

import torch
from torch import nn

from agents.learner.flat_adam import Adam, FlatParameters

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0
HALF_LOG_TWO_PI = 0.5 * math.log(2 * math.pi)
LAYER_NORM_EPS = 1e-5  # as torch.nn.LayerNorm's


@dataclasses.dataclass(frozen=True)
class Config:
  """SAC hyper-parameters; defaults are §3's."""
  hidden: int = 100              # units in each of the two hidden layers
  gamma: float = 0.99            # discount γ
  alpha: float = 0.2             # entropy temperature α (initial value when tuned)
  autotune: bool = False         # learn α towards entropy −|A| (Haarnoja et al., 2018b)
  tau: float = 0.005             # Polyak rate of the target critics
  actor_lr: float = 3e-4
  critic_lr: float = 3e-4
  alpha_lr: float = 3e-4
  batch_size: int = 256
  symmetry_loss_weight: float = 0.0  # initial ω_s of the actor mirror loss; 0 leaves it out
  actor_average_rate: float = 0.0    # Polyak rate of the evaluated actor; 0: the actor itself
  critic_layer_norm: bool = False    # normalise each hidden layer of the critics (`TwinQ`)


class Actor(nn.Module):
  """π(a|s): a Gaussian squashed by tanh into [-1, 1]^action_size."""

  def __init__(self, obs_size, action_size, hidden):
    super().__init__()
    first, second, head = self.layer_sizes(obs_size, action_size, hidden)
    self.trunk = nn.Sequential(nn.Linear(*first), nn.ReLU(), nn.Linear(*second), nn.ReLU())
    self.head = nn.Linear(*head)
    self.layers = (self.trunk[0], self.trunk[2], self.head)  # a plain tuple: not registered twice

  @staticmethod
  def layer_sizes(obs_size, action_size, hidden):
    """(inputs, outputs) of the two hidden layers and of the head (mean and log σ)."""
    return (obs_size, hidden), (hidden, hidden), (hidden, 2 * action_size)

  @classmethod
  def parameter_count(cls, obs_size, action_size, hidden):
    """The number of parameters of an actor of these sizes, without building one."""
    return sum((inputs + 1) * outputs
               for inputs, outputs in cls.layer_sizes(obs_size, action_size, hidden))

  def activations(self, obs):
    """[obs, hidden 1, hidden 2, head output (μ, raw log σ)]: the forward pass, its
    activations kept for the learner's backward pass."""
    x = [obs]
    for i, layer in enumerate(self.layers):
      y = nn.functional.linear(x[-1], layer.weight, layer.bias)  # what `layer(x)` computes
      x.append(y.relu_() if i < 2 else y)
    return x

  def distribution(self, obs):
    """(μ, log σ) of the pre-tanh Gaussian, log σ clamped to [LOG_STD_MIN, LOG_STD_MAX]."""
    mean, log_std = self.activations(obs)[-1].chunk(2, dim=-1)
    return mean, torch.clamp(log_std, LOG_STD_MIN, LOG_STD_MAX)

  def forward(self, obs):
    """The deterministic action tanh(μ)."""
    return torch.tanh(self.distribution(obs)[0])


def relu_backward_(grad, output):
  """Zeroes `grad` in place where the ReLU's `output` is not positive (autograd's own kernel)."""
  return torch.ops.aten.threshold_backward.grad_input(grad, output, 0.0, grad_input=grad)


def log_one_minus_tanh_squared(u):
  """log(1 − tanh(u)²) = 2·(log 2 − u − softplus(−2u)), stable for large |u|."""
  return 2.0 * (math.log(2.0) - u - nn.functional.softplus(-2.0 * u))


class Activations(list):
  """A critic's forward pass, [inputs, hidden 1, hidden 2, Q], and with layer norms their
  inputs z, means and 1/σ per hidden layer in `norms`, for the backward pass."""

  def __init__(self, first):
    super().__init__([first])
    self.norms = []


def twin_layers(sizes):
  """(weights, biases) of two networks with layers of `sizes` units, stacked along a leading
  axis of 2: (2, in, out) and (2, 1, out) per layer, from PyTorch's default initialisation."""
  weights, biases = nn.ParameterList(), nn.ParameterList()
  for fan_in, fan_out in zip(sizes, sizes[1:]):
    layers = [nn.Linear(fan_in, fan_out) for _ in range(2)]
    weights.append(nn.Parameter(torch.stack([l.weight.T.detach() for l in layers])))
    biases.append(nn.Parameter(torch.stack([l.bias[None].detach() for l in layers])))
  return weights, biases


class TwinQ(nn.Module):
  """Two Q(s, a) networks evaluated together: weights are stacked along a leading axis of 2.

  With `layer_norm`, each hidden layer's pre-activations are normalised over its units before
  the ReLU (layer normalisation, Ba et al. 2016, where RLPD's and SimBa's critics place it),
  without their learned gain and bias, so no parameter is added.
  """

  def __init__(self, obs_size, action_size, hidden, layer_norm=False):
    super().__init__()
    self.layer_norm = layer_norm
    self.weights, self.biases = twin_layers([obs_size + action_size, hidden, hidden, 1])
    # (weight, bias) per layer as a plain list: iterating a ParameterList is slow per pass.
    self.layers = list(zip(self.weights, self.biases))

  def forward(self, obs, action):
    """(2, batch) Q values."""
    return self.activations(torch.cat([obs, action], dim=-1))[-1].squeeze(-1)

  def activations(self, inputs):
    """[inputs (2, B, in), hidden 1, hidden 2, Q (2, B, 1)] for (B, in) `inputs` = [obs, action],
    kept for the backward pass (`Activations`)."""
    x = inputs.expand(len(self.layers[0][0]), -1, -1)
    out = Activations(x)
    last = len(self.layers) - 1
    for i, (w, b) in enumerate(self.layers):
      x = torch.baddbmm(b, x, w)
      if i < last and self.layer_norm:
        normalised, mean, inverse_std = torch.native_layer_norm(x, x.shape[-1:], None, None,
                                                                LAYER_NORM_EPS)
        out.norms.append((x, mean, inverse_std))
        x = normalised.relu_()
      elif i < last:
        x = x.relu_()
      out.append(x)
    return out

  def backward(self, activations, grad_q, grads=None, input_columns=None):
    """Backpropagates dL/dQ (2, B) from the Q values of `activations`.

    Fills `grads` (in `parameters()` order: the weights, then the biases) when given, and
    returns dL/d input for the columns `input_columns` (a slice), summed over both critics,
    (B, columns), when given.
    """
    upstream = grad_q.unsqueeze(-1)
    n = len(self.layers)
    for i in reversed(range(n)):
      w, below = self.layers[i][0], activations[i]
      if grads is not None:
        torch.bmm(below.transpose(1, 2), upstream, out=grads[i])
        torch.sum(upstream, 1, keepdim=True, out=grads[n + i])
      if i == 0:
        break
      # The Q layer has one output: its product is an outer product, cheaper broadcast.
      upstream = (upstream * w.transpose(1, 2) if w.shape[-1] == 1
                  else torch.bmm(upstream, w.transpose(1, 2)))
      relu_backward_(upstream, below)
      if self.layer_norm:  # through x̂ = (z − mean z)/σ, with autograd's own kernel
        z, mean, inverse_std = activations.norms[i - 1]
        upstream = torch.ops.aten.native_layer_norm_backward(
            upstream, z, z.shape[-1:], mean, inverse_std, None, None, (True, False, False))[0]
    if input_columns is not None:
      return torch.bmm(upstream, self.layers[0][0][:, input_columns].transpose(1, 2)).sum(0)
    return None


def with_mirrored(obs, mirror_obs_index):
  """[s; Ψ_o(s)]: the rows of `obs`, then their mirror images."""
  return torch.cat([obs, obs[:, mirror_obs_index]])


def f_sym_of(actions, mirror_action_index):
  """Eq. 7, f_sym = −|π(s) − Ψ_a(π(Ψ_o(s)))|² per row s, from the deterministic actions
  [π(s); π(Ψ_o(s))] of `with_mirrored` rows: torch tensors or numpy arrays."""
  rows = len(actions) // 2
  action, mirrored = actions[:rows], actions[rows:]
  return -((action - mirrored[:, mirror_action_index])**2).sum(-1)


class SAC:
  """The learner: networks, optimiser, and `update`, one per environment step."""

  TARGET_CRITICS = True  # Polyak-averaged target critics give the TD target (CrossQ: none)
  SPLIT_UPDATE = True    # its update's parts may run in two processes (actor_worker.Updates)

  def __init__(self, obs_size, action_size, config=Config(), mirror=None):
    """Args: `mirror` = (observation permutation, action permutation), needed for symmetry."""
    if config.symmetry_loss_weight and mirror is None:
      raise ValueError('the symmetry loss needs the mirror permutations')
    self.config = config
    self.actor = Actor(obs_size, action_size, config.hidden)
    self.critic = self.build_critic(obs_size, action_size, config)
    self.critic_target = self.build_critic(obs_size, action_size, config)
    self._actor_size = sum(p.numel() for p in self.actor.parameters())
    self.params = FlatParameters(self.actor, self.critic)
    self.target_params = FlatParameters(self.critic_target)
    self.target_params.data.copy_(self.params.data[self._actor_size:])
    for module in (self.actor, self.critic, self.critic_target):
      module.requires_grad_(False)
    self.optimizer = Adam(self.params.data, [
        (self._actor_size, config.actor_lr),
        (self.params.data.numel() - self._actor_size, config.critic_lr)])
    self.log_alpha = torch.tensor([math.log(config.alpha)])
    self.alpha_optimizer = Adam(self.log_alpha, config.alpha_lr) if config.autotune else None
    self.target_entropy = -float(action_size)  # −|A|
    self.mirror = (None if mirror is None else
                   tuple(torch.as_tensor(index, dtype=torch.long) for index in mirror))
    self.symmetry_loss_weight = config.symmetry_loss_weight  # the trainer sets ω_s per phase.
    self.obs_size, self.action_size = obs_size, action_size
    # The actor that is evaluated and saved: the actor itself, or with `actor_average_rate` a
    # Polyak average of its weights over about 1/rate updates (weight averaging, Nikishin et
    # al. 2018), which neither learning nor acting uses. A copy, so no random draw changes.
    self.actor_average = None
    if config.actor_average_rate:
      if not 0 < config.actor_average_rate <= 1:
        raise ValueError(f'actor_average_rate must be in [0, 1], got {config.actor_average_rate!r}')
      self.actor_average = copy.deepcopy(self.actor)
      self.average_params = FlatParameters(self.actor_average)

  def build_critic(self, obs_size, action_size, config):
    """The twin critics (and, built the same, their targets)."""
    return TwinQ(obs_size, action_size, config.hidden, config.critic_layer_norm)

  @property
  def actor_parameters(self):
    """The actor's parameters as one flat tensor (a view: it changes with each update)."""
    return self.params.data[:self._actor_size]

  @property
  def evaluated_actor(self):
    """The actor that evaluations, the gate and the policy files use (see `__init__`)."""
    return self.actor if self.actor_average is None else self.actor_average

  @property
  def alpha(self):  # the temperature α, a 0-d tensor
    return self.log_alpha.exp()[0]

  @torch.no_grad()
  def update(self, obs, action, reward, next_obs, discount):
    """One SAC update (Haarnoja et al., 2018, Alg. 1) on a batch: both losses' gradients at the
    same θ, then `step`. Returns its metrics. `agents.learner.actor_worker.Updates` runs the same
    functions, split over two processes."""
    omega_s = self.symmetry_loss_weight
    noise, next_noise = draw_noise(self, len(obs), omega_s)
    return self.step(*self.gradients(obs, action, reward, next_obs, discount, noise, next_noise,
                                     float(self.alpha), omega_s))

  @torch.no_grad()
  def gradients(self, obs, action, reward, next_obs, discount, noise, next_noise, alpha,
                omega_s):
    """Fills `self.params.grad` with d(critic loss + actor loss)/dθ at the current θ, for the
    noise of `draw_noise`, temperature α and mirror-loss weight ω_s; returns (critic loss,
    actor loss, Q(s, a), log π(ã|s))."""
    target = td_target(self, reward, next_obs, discount, next_noise, alpha)
    actor_loss, log_prob = actor_gradients(self, obs, noise, alpha, omega_s)
    critic_loss, q = critic_gradients(self, obs, action, target)
    return critic_loss, actor_loss, q, log_prob

  @torch.no_grad()
  def step(self, critic_loss, actor_loss, q, log_prob):
    """Applies the gradients in `self.params.grad`: one Adam step of critics and actor (and
    α), then the Polyak averages of the target critics (and of the evaluated actor). Returns
    the update's metrics."""
    self.optimizer.step(self.params.grad)
    if self.alpha_optimizer is not None:  # loss −log α·(log π + target entropy), averaged
      self.alpha_optimizer.step(-(log_prob + self.target_entropy).mean().reshape(1))
    if self.TARGET_CRITICS:
      self.target_params.data.lerp_(self.params.data[self._actor_size:], self.config.tau)
    if self.actor_average is not None:
      self.average_params.data.lerp_(self.actor_parameters, self.config.actor_average_rate)
    return {'critic_loss': critic_loss, 'actor_loss': actor_loss, 'q': q.mean(),
            'entropy': -log_prob.mean()}

  def _stateful(self):  # the parts with a state_dict; α's optimiser only when α is tuned
    tuned = ('alpha_optimizer',) if self.alpha_optimizer is not None else ()
    averaged = ('actor_average',) if self.actor_average is not None else ()
    return ('actor', 'critic', 'critic_target', 'optimizer') + tuned + averaged

  def state_dict(self):
    return {**{name: getattr(self, name).state_dict() for name in self._stateful()},
            'log_alpha': self.log_alpha.clone()}

  def load_state_dict(self, state):
    for name in self._stateful():  # the actor before its average
      if name == 'actor_average' and name not in state:  # saved without one: it starts here
        self.average_params.data.copy_(self.actor_parameters)
      else:
        getattr(self, name).load_state_dict(state[name])
    self.log_alpha.copy_(state['log_alpha'].reshape(1))


# The update's parts, as functions of the learner `agent` (a `SAC`). `SAC.update` runs them in
# one process; `agents.learner.actor_worker.Updates` runs the TD target and the actor's part in
# another.


def draw_noise(agent, batch, omega_s):
  """(ε for ã ~ π(·|s), ε' for a' ~ π(·|s')), standard normal (batch, action_size) each, in
  one draw from torch's global stream. With the mirror loss (ω_s > 0) the draw also covers the
  Ψ_o(s) rows, which use none (`policy_outputs` reads the first `batch` rows): so runs with the
  mirror loss keep the random stream with which they were recorded."""
  n_policy = batch * (2 if omega_s else 1)  # rows [s; Ψ_o(s) when used]
  noise = torch.randn(n_policy + batch, agent.action_size)
  return noise[:batch], noise[n_policy:]


def policy_outputs(actor, obs, noise):
  """`actor` on `obs`, and a = tanh(μ + σ·noise) with log π(a|s) for its first len(noise)
  rows; returns (layer activations, μ, raw log σ, clamped log σ, σ, a, log π)."""
  x = actor.activations(obs)
  mean, raw_log_std = x[-1].chunk(2, dim=-1)
  log_std = raw_log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)
  rows = len(noise)
  std = log_std[:rows].exp()
  pre_tanh = torch.addcmul(mean[:rows], std, noise)
  action = torch.tanh(pre_tanh)
  log_prob = (-0.5 * noise**2 - log_std[:rows] - HALF_LOG_TWO_PI
              - log_one_minus_tanh_squared(pre_tanh)).sum(-1)
  return x, mean, raw_log_std, log_std, std, action, log_prob


@torch.no_grad()
def td_target(agent, reward, next_obs, discount, next_noise, alpha):
  """The TD target y = r + γ·discount·(min_k Q'_k(s', a') − α log π(a'|s')) from the target
  critics, with a' = tanh(μ(s') + σ(s')·next_noise); (B,)."""
  *_, next_action, next_log_prob = policy_outputs(agent.actor, next_obs, next_noise)
  next_q = agent.critic_target(next_obs, next_action).min(0).values
  return reward + agent.config.gamma * discount * (next_q - alpha * next_log_prob)


@torch.no_grad()
def critic_gradients(agent, obs, action, target):
  """Fills the critics' part of `agent.params.grad` with d(critic loss)/dθ_Q, for the critic
  loss Σ_k mean (Q_k(s, a) − y)² with y = `target`. Returns (critic loss, Q(s, a) (2, B))."""
  acts = agent.critic.activations(torch.cat([obs, action], dim=-1))
  q = acts[-1].squeeze(-1)
  error = q - target
  batch = len(obs)
  agent.critic.backward(acts, error * (2.0 / batch),
                        grads=agent.params.grads[2 * len(agent.actor.layers):])
  return (error**2).sum() / batch, q


@torch.no_grad()
def actor_gradients(agent, obs, noise, alpha, symmetry_loss_weight):
  """Fills the actor's part of `agent.params.grad` with d(actor loss)/dθ_π.

  Actor loss: mean(α log π(ã|s) − min_k Q_k(s, ã)), ã = tanh(μ(s) + σ(s)·noise), through
  critics held fixed, plus ω_s = `symmetry_loss_weight` times the mean mirror deviation
  (left out at 0). Returns (actor loss, log π(ã|s) (B,)).
  """
  batch = len(obs)
  symmetric = bool(symmetry_loss_weight)
  rows = with_mirrored(obs, agent.mirror[0]) if symmetric else obs
  x, mean, raw_log_std, log_std, std, a_pi, log_prob_pi = policy_outputs(agent.actor, rows,
                                                                          noise)
  acts = agent.critic.activations(torch.cat([obs, a_pi], dim=-1))
  q_pi = acts[-1].squeeze(-1)
  first = q_pi[0] <= q_pi[1]  # which critic min() picks
  actor_loss = (alpha * log_prob_pi - torch.where(first, q_pi[0], q_pi[1])).mean()
  grad_q_pi = torch.stack([first, ~first]) * (-1.0 / batch)
  grad_action = agent.critic.backward(acts, grad_q_pi, input_columns=slice(obs.shape[1], None))

  # d/du of the actor loss through a = tanh(u) and through log π, whose u-dependence is
  # −log(1 − tanh²u) (derivative 2a); log π also has −log σ directly.
  grad_log_prob = alpha / batch
  grad_mean = grad_action * (1 - a_pi**2) + (2 * grad_log_prob) * a_pi  # = d/du
  grad_log_std = grad_mean * std * noise - grad_log_prob
  if symmetric:  # ω_s·mean|tanh(μ(s)) − Ψ_a tanh(μ(Ψ_o s))|², deterministic actions
    det = torch.tanh(mean)
    here, there = det[:batch], det[batch:]
    deviation = here - there[:, agent.mirror[1]]
    actor_loss = actor_loss + symmetry_loss_weight * (deviation**2).sum(-1).mean()
    g = 2 * symmetry_loss_weight / batch * deviation
    grad_det = torch.cat([g, -g[:, torch.argsort(agent.mirror[1])]])
    # Ψ_o(s) rows get no gradient from the SAC loss, only from the mirror term.
    grad_mean = torch.cat([grad_mean, torch.zeros_like(grad_mean)]) + grad_det * (1 - det**2)
    grad_log_std = torch.cat([grad_log_std, torch.zeros_like(grad_log_std)])
  in_range = log_std == raw_log_std  # the clamp passes gradient inside its range
  upstream = torch.cat([grad_mean, grad_log_std * in_range], dim=-1)
  grads = agent.params.grads
  layers = agent.actor.layers
  for i in reversed(range(len(layers))):
    below = x[i]
    torch.mm(upstream.t(), below, out=grads[2 * i])
    torch.sum(upstream, 0, out=grads[2 * i + 1])
    if i > 0:
      upstream = relu_backward_(torch.mm(upstream, layers[i].weight), below)
  return actor_loss, log_prob_pi
