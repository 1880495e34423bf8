"""Plain-torch references for the learner's actor: sampling and f_sym (Eq. 7)."""

import torch

from agents import sac


def sample(actor, obs, generator=None):
  """a ~ π(·|obs) = tanh(μ + σ·ε), ε ~ N(0, 1) from `generator` (default: torch's global)."""
  with torch.no_grad():
    mean, log_std = actor.distribution(obs)
    return torch.tanh(mean + log_std.exp() * torch.randn(mean.shape, generator=generator))


def f_sym(actor, obs, mirror_obs_index, mirror_action_index):
  """Eq. 7 per row of `obs`, −|π(s) − Ψ_a(π(Ψ_o(s)))|², with `actor`'s deterministic actions."""
  with torch.no_grad():
    rows = sac.with_mirrored(obs, torch.as_tensor(mirror_obs_index))
    return sac.f_sym_of(actor(rows), mirror_action_index)
