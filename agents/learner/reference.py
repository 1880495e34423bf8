"""SAC's losses written with autograd: the algorithm to read first.

`agents.learner.sac` computes the same gradients with its backward pass written out by hand,
and runs them on flat parameters (`agents.learner.flat_adam`), because at the paper's sizes
autograd's bookkeeping outweighs the arithmetic (BUILD_NOTES, *The agent*).
`tests/test_sac.py` checks the two equal on the same batch and noise; `sample` and `f_sym`
are the plain readings of the actor's draw and of Eq. 7 that the collector's are checked
against. Nothing here is used in training.
"""

import copy
import math

import torch


def losses(agent, obs, action, reward, next_obs, discount, seed):
  """One SAC update's losses (Haarnoja et al., 2018) on copies of `agent`'s networks, with the
  noise drawn after `torch.manual_seed(seed)` as `sac.draw_noise` draws it.

  Returns (critic loss, actor loss, Q(s, a) (2, B), log π(ã|s) (B,), d(critic + actor
  loss)/dθ flat, in `agent.params` order).
  """
  config = agent.config
  actor = copy.deepcopy(agent.actor).requires_grad_(True)
  critic = copy.deepcopy(agent.critic).requires_grad_(True)
  frozen_critic = copy.deepcopy(agent.critic)  # the actor's loss holds the critics fixed
  torch.manual_seed(seed)
  weight = agent.symmetry_loss_weight
  rows = [obs, obs[:, agent.mirror[0]]] if weight else [obs]
  n, n_policy = len(obs), len(rows) * len(obs)
  # ã ~ π(·|s) for the policy rows and a' ~ π(·|s') for the TD target, in one draw.
  mean, log_std = actor.distribution(torch.cat(rows + [next_obs]))
  u = mean + log_std.exp() * torch.randn_like(mean)
  a = torch.tanh(u)
  log_sech_squared = -2 * (u.abs() + torch.log1p(torch.exp(-2 * u.abs())) - math.log(2))
  log_prob = (torch.distributions.Normal(mean, log_std.exp()).log_prob(u)
              - log_sech_squared).sum(-1)
  alpha = float(agent.alpha)
  with torch.no_grad():  # y = r + γ·discount·(min_k Q'_k(s', a') − α log π(a'|s'))
    target = reward + config.gamma * discount * (
        agent.critic_target(next_obs, a[n_policy:]).min(0).values - alpha * log_prob[n_policy:])
  q = critic(obs, action)
  critic_loss = sum(((q[i] - target)**2).mean() for i in range(2))
  actor_loss = (alpha * log_prob[:n] - frozen_critic(obs, a[:n]).min(0).values).mean()
  if weight:  # Eq. 7 as a loss on the deterministic actions (Yu et al., 2018)
    deterministic = torch.tanh(mean[:n_policy])
    actor_loss = actor_loss + weight * (
        (deterministic[:n] - deterministic[n:, agent.mirror[1]])**2).sum(-1).mean()
  (critic_loss + actor_loss).backward()
  grads = torch.cat([p.grad.reshape(-1) for p in [*actor.parameters(), *critic.parameters()]])
  return critic_loss, actor_loss, q, log_prob[:n], grads


def sample(actor, obs, generator=None):
  """a ~ π(·|obs) = tanh(μ + σ·ε), ε ~ N(0, 1) from `generator` (default: torch's global)."""
  with torch.no_grad():
    mean, log_std = actor.distribution(obs)
    return torch.tanh(mean + log_std.exp() * torch.randn(mean.shape, generator=generator))


def f_sym(actor, obs, mirror_obs_index, mirror_action_index):
  """Eq. 7 per row of `obs`, −|π(s) − Ψ_a(π(Ψ_o(s)))|², with `actor`'s deterministic actions."""
  with torch.no_grad():
    action, mirrored = actor(obs), actor(obs[:, mirror_obs_index])
    return -((action - mirrored[:, mirror_action_index])**2).sum(-1)
