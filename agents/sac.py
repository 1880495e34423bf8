"""Soft actor-critic (Haarnoja et al., 2018) at the paper's sizes, in one file.

Actor: tanh-squashed Gaussian, two hidden layers of 100 units. Critics: twin Q networks of the
same size, fused into one batched network (one `baddbmm` per layer for both), with
Polyak-averaged targets. Fixed temperature α = 0.2 by default, automatic tuning as an option.
The symmetry term of Eq. 7 is here too: as a reward (`f_sym`) or as an actor loss (Yu et al.).
"""

import dataclasses
import math

import torch
from torch import nn

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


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


class Actor(nn.Module):
  """π(a|s): a Gaussian squashed by tanh into [-1, 1]^action_size."""

  def __init__(self, obs_size, action_size, hidden):
    super().__init__()
    self.trunk = nn.Sequential(nn.Linear(obs_size, hidden), nn.ReLU(),
                               nn.Linear(hidden, hidden), nn.ReLU())
    self.head = nn.Linear(hidden, 2 * action_size)

  def distribution(self, obs):
    mean, log_std = self.head(self.trunk(obs)).chunk(2, dim=-1)
    return mean, torch.clamp(log_std, LOG_STD_MIN, LOG_STD_MAX)

  def forward(self, obs):
    """The deterministic action tanh(mean)."""
    return torch.tanh(self.distribution(obs)[0])

  def sample(self, obs):
    """(action, log π(action|obs)) with the reparameterisation trick."""
    mean, log_std = self.distribution(obs)
    std = log_std.exp()
    pre_tanh = mean + std * torch.randn_like(mean)
    action = torch.tanh(pre_tanh)
    return action, squashed_log_prob(pre_tanh, mean, log_std)


def squashed_log_prob(pre_tanh, mean, log_std):
  """log π of tanh(pre_tanh) for pre_tanh ~ N(mean, exp(log_std)²), summed over dimensions.

  Uses log(1 − tanh(u)²) = 2·(log 2 − u − softplus(−2u)), stable for large |u|.
  """
  gaussian = -0.5 * ((pre_tanh - mean) / log_std.exp())**2 - log_std - 0.5 * math.log(2 * math.pi)
  correction = 2.0 * (math.log(2.0) - pre_tanh - nn.functional.softplus(-2.0 * pre_tanh))
  return (gaussian - correction).sum(-1)


class TwinQ(nn.Module):
  """Two Q(s, a) networks evaluated together: weights are stacked along a leading axis of 2."""

  def __init__(self, obs_size, action_size, hidden, n=2):
    super().__init__()
    sizes = [obs_size + action_size, hidden, hidden, 1]
    self.weights = nn.ParameterList()
    self.biases = nn.ParameterList()
    for fan_in, fan_out in zip(sizes, sizes[1:]):
      layers = [nn.Linear(fan_in, fan_out) for _ in range(n)]  # PyTorch's default init
      self.weights.append(nn.Parameter(torch.stack([l.weight.T.detach() for l in layers])))
      self.biases.append(nn.Parameter(torch.stack([l.bias[None].detach() for l in layers])))

  def forward(self, obs, action, detach_weights=False):
    """(2, batch) Q values; with `detach_weights`, gradients reach the inputs only."""
    x = torch.cat([obs, action], dim=-1).expand(len(self.weights[0]), -1, -1)
    last = len(self.weights) - 1
    for i, (w, b) in enumerate(zip(self.weights, self.biases)):
      if detach_weights:
        w, b = w.detach(), b.detach()
      x = torch.baddbmm(b, x, w)
      if i < last:
        x = torch.relu(x)
    return x.squeeze(-1)


def mirror_deviation(actor, obs, mirror_obs_index, mirror_action_index):
  """|π(s) − Ψ_a(π(Ψ_o(s)))|² per row of `obs`, with deterministic actions (Eq. 7 without −)."""
  both = actor(torch.cat([obs, obs[:, mirror_obs_index]]))
  action, mirrored = both.chunk(2)
  return ((action - mirrored[:, mirror_action_index])**2).sum(-1)


class SAC:
  """The learner: networks, optimisers and one `update` per environment step."""

  def __init__(self, obs_size, action_size, config=Config(), mirror=None):
    """Args: `mirror` = (observation permutation, action permutation), needed for symmetry."""
    self.config = config
    self.actor = Actor(obs_size, action_size, config.hidden)
    self.critic = TwinQ(obs_size, action_size, config.hidden)
    self.critic_target = TwinQ(obs_size, action_size, config.hidden)
    self.critic_target.load_state_dict(self.critic.state_dict())
    self.critic_target.requires_grad_(False)
    self.log_alpha = torch.tensor(math.log(config.alpha), requires_grad=config.autotune)
    self.target_entropy = -float(action_size)
    self.optimizer = torch.optim.Adam([
        {'params': self.actor.parameters(), 'lr': config.actor_lr},
        {'params': self.critic.parameters(), 'lr': config.critic_lr}], fused=True)
    self.alpha_optimizer = (torch.optim.Adam([self.log_alpha], lr=config.alpha_lr)
                            if config.autotune else None)
    if mirror is not None:
      mirror = tuple(torch.as_tensor(index, dtype=torch.long) for index in mirror)
    self.mirror = mirror
    self.symmetry_loss_weight = config.symmetry_loss_weight  # the trainer sets ω_s per phase.
    if config.symmetry_loss_weight and mirror is None:
      raise ValueError('the symmetry loss needs the mirror permutations')
    self._critic_params = list(self.critic.parameters())
    self._target_params = list(self.critic_target.parameters())

  @property
  def alpha(self):
    return self.log_alpha.detach().exp()

  @torch.no_grad()
  def act(self, obs, deterministic=False):
    """Actions for a (batch, obs_size) tensor: sampled, or tanh(mean) when `deterministic`."""
    return self.actor(obs) if deterministic else self.actor.sample(obs)[0]

  @torch.no_grad()
  def f_sym(self, obs):
    """Eq. 7, f_sym = −|π(s) − Ψ_a(π(Ψ_o(s)))|², per row of `obs`."""
    return -mirror_deviation(self.actor, obs, *self.mirror)

  def losses(self, obs, action, reward, next_obs, discount):
    """Critic and actor losses from one actor pass over [obs; next_obs].

    Critic: soft Bellman error of both critics, bootstrapping with γ·discount. Actor:
    E[α·log π(a|s) − min Q(s, a)] through critics whose weights are detached, so one backward
    pass gives both gradients (the simultaneous update of Haarnoja et al., 2018, Alg. 1), plus
    ω_s times the mirror loss when configured.
    """
    batch = len(obs)
    new_action, log_prob = self.actor.sample(torch.cat([obs, next_obs]))
    with torch.no_grad():
      next_q = self.critic_target(next_obs, new_action[batch:]).min(0).values
      target = reward + self.config.gamma * discount * (
          next_q - self.alpha * log_prob[batch:])
    q = self.critic(obs, action)
    critic_loss = ((q - target)**2).mean(1).sum()
    log_prob = log_prob[:batch]
    q_new = self.critic(obs, new_action[:batch], detach_weights=True).min(0).values
    actor_loss = (self.alpha * log_prob - q_new).mean()
    if self.symmetry_loss_weight:
      actor_loss = actor_loss + self.symmetry_loss_weight * mirror_deviation(
          self.actor, obs, *self.mirror).mean()
    return critic_loss, actor_loss, q, log_prob

  def update(self, obs, action, reward, next_obs, discount):
    """One gradient step of critics and actor (and α), then the Polyak update."""
    critic_loss, actor_loss, q, log_prob = self.losses(obs, action, reward, next_obs, discount)
    self.optimizer.zero_grad(set_to_none=True)
    (critic_loss + actor_loss).backward()
    self.optimizer.step()
    if self.alpha_optimizer is not None:
      alpha_loss = -(self.log_alpha * (log_prob.detach() + self.target_entropy)).mean()
      self.alpha_optimizer.zero_grad(set_to_none=True)
      alpha_loss.backward()
      self.alpha_optimizer.step()
    with torch.no_grad():
      torch._foreach_lerp_(self._target_params, self._critic_params, self.config.tau)
    return {'critic_loss': critic_loss.detach(), 'actor_loss': actor_loss.detach(),
            'q': q.detach().mean(), 'entropy': -log_prob.detach().mean()}

  def state_dict(self):
    state = {
        'actor': self.actor.state_dict(), 'critic': self.critic.state_dict(),
        'critic_target': self.critic_target.state_dict(),
        'optimizer': self.optimizer.state_dict(),
        'log_alpha': self.log_alpha.detach().clone(),
    }
    if self.alpha_optimizer is not None:
      state['alpha_optimizer'] = self.alpha_optimizer.state_dict()
    return state

  def load_state_dict(self, state):
    self.actor.load_state_dict(state['actor'])
    self.critic.load_state_dict(state['critic'])
    self.critic_target.load_state_dict(state['critic_target'])
    self.optimizer.load_state_dict(state['optimizer'])
    with torch.no_grad():
      self.log_alpha.copy_(state['log_alpha'])
    if self.alpha_optimizer is not None:
      self.alpha_optimizer.load_state_dict(state['alpha_optimizer'])
