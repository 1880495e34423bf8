"""CrossQ (Bhatt, Palenicek et al., ICLR 2024) in its critics-only form: SAC without target
critics, with batch renormalisation (Ioffe, 2017) before each layer of the critics, and the TD
target's next state-action pairs sent through the critics in one batch with the current ones,
so that the two share the batch statistics.

The actor is SAC's (`agents.learner.sac.Actor`), so policy files, the collector and the gate
are unchanged; its loss reads the critics at their running statistics, as this update's
training pass left them. CrossQ's paper also normalises the actor, uses wider critics, Adam's
β1 = 0.5 and an actor update every third step; these are left out (BUILD_NOTES, *Time to the
gate*).

Written with autograd, as plain as `agents.learner.reference`, in one process (no actor
worker).
`tests/test_crossq.py` checks the batch renormalisation against its definition and the update
against the losses written out.
"""

import torch
from torch import nn

from agents.learner import sac

MOMENTUM = 0.01          # running statistics' rate per training pass, as CrossQ's
EPS = 1e-3               # added to the variances, as CrossQ's
WARMUP_UPDATES = 100_000  # plain batch normalisation before this many training passes
R_MAX, D_MAX = 3.0, 5.0  # the clamps of the renormalisation's r and d


class BatchRenorm(nn.Module):
  """Batch renormalisation of (twins, batch, features) inputs over the batch, per twin.

  Training passes normalise by the batch's mean and standard deviation σ_B; after the warm-up,
  x̂ = (x − μ_B)/σ_B · r + d with r = σ_B/σ and d = (μ_B − μ)/σ from the running statistics
  (μ, σ), clamped and held constant in the gradient, which makes the output the running
  statistics' normalisation whenever the clamps do not bind. Evaluation passes use (μ, σ).
  A learned scale and shift follow.
  """

  def __init__(self, features, twins=2):
    super().__init__()
    self.scale = nn.Parameter(torch.ones(twins, 1, features))
    self.shift = nn.Parameter(torch.zeros(twins, 1, features))
    self.register_buffer('running_mean', torch.zeros(twins, 1, features))
    self.register_buffer('running_var', torch.ones(twins, 1, features))
    self.register_buffer('passes', torch.zeros((), dtype=torch.long))

  def forward(self, x, training):
    if training:
      mean = x.mean(1, keepdim=True)
      centred = x - mean
      var = centred.square().mean(1, keepdim=True)  # faster here than torch.var_mean
      std = (var + EPS).sqrt()
      normalised = centred / std
      if self.passes >= WARMUP_UPDATES:
        running_std = (self.running_var + EPS).sqrt()
        r = (std / running_std).clamp(1 / R_MAX, R_MAX).detach()
        d = ((mean - self.running_mean) / running_std).clamp(-D_MAX, D_MAX).detach()
        normalised = normalised * r + d
      with torch.no_grad():
        unbiased = var * (x.shape[1] / (x.shape[1] - 1))
        self.running_mean.lerp_(mean, MOMENTUM)
        self.running_var.lerp_(unbiased, MOMENTUM)
        self.passes += 1
    else:
      normalised = (x - self.running_mean) / (self.running_var + EPS).sqrt()
    return normalised * self.scale + self.shift


class RenormTwinQ(nn.Module):
  """Twin Q(s, a) networks, stacked as `sac.TwinQ`'s, with batch renormalisation before each
  of their three layers (the input's too, as CrossQ's critics)."""

  def __init__(self, obs_size, action_size, hidden):
    super().__init__()
    sizes = [obs_size + action_size, hidden, hidden, 1]
    self.norms = nn.ModuleList(BatchRenorm(n) for n in sizes[:-1])
    self.weights, self.biases = sac.twin_layers(sizes)

  def forward(self, obs, action, training=False):
    """(2, batch) Q values; `training` passes normalise by the batch and update the running
    statistics."""
    x = torch.cat([obs, action], dim=-1).expand(2, -1, -1)
    for i, (norm, w, b) in enumerate(zip(self.norms, self.weights, self.biases)):
      x = torch.baddbmm(b, norm(x, training), w)
      if i < len(self.weights) - 1:
        x = torch.relu(x)
    return x.squeeze(-1)


class CrossQ(sac.SAC):
  """`sac.SAC` with CrossQ's critics: `RenormTwinQ`, no target critics, and the losses'
  gradients from autograd. `critic_target` is built but never read or averaged."""

  TARGET_CRITICS = False
  SPLIT_UPDATE = False

  def build_critic(self, obs_size, action_size, config):
    return RenormTwinQ(obs_size, action_size, config.hidden)

  @torch.no_grad()
  def gradients(self, obs, action, reward, next_obs, discount, noise, next_noise, alpha,
                omega_s):
    """`sac.SAC.gradients` for CrossQ: the TD target y = r + γ·discount·(min_k Q_k(s', a') −
    α log π(a'|s')) from the critics themselves, in one training pass with Q(s, a), held
    constant; the critic loss Σ_k mean (Q_k(s, a) − y)²; the actor loss (with the mirror
    term) through the critics at their running statistics, which it does not train."""
    batch = len(obs)
    *_, next_action, next_log_prob = sac.policy_outputs(self.actor, next_obs, next_noise)
    actor_params, critic_params = list(self.actor.parameters()), list(self.critic.parameters())
    with torch.enable_grad():
      for p in actor_params + critic_params:
        p.requires_grad_(True)
      try:
        q_both = self.critic(torch.cat([obs, next_obs]), torch.cat([action, next_action]),
                             training=True)
        q, next_q = q_both[:, :batch], q_both[:, batch:].detach()
        target = reward + self.config.gamma * discount * (
            next_q.min(0).values - alpha * next_log_prob)
        critic_loss = ((q - target)**2).mean(1).sum()
        critic_grads = torch.autograd.grad(critic_loss, critic_params)
        actor_loss, log_prob = self._actor_loss(obs, noise, alpha, omega_s)
        actor_grads = torch.autograd.grad(actor_loss, actor_params)
      finally:
        for p in actor_params + critic_params:
          p.requires_grad_(False)
    for view, grad in zip(self.params.grads, actor_grads + critic_grads):
      view.copy_(grad)
    return critic_loss.detach(), actor_loss.detach(), q.detach(), log_prob.detach()

  def _actor_loss(self, obs, noise, alpha, omega_s):
    """mean(α log π(ã|s) − min_k Q_k(s, ã)) (+ ω_s times the mirror term of
    `sac.actor_gradients`), and log π(ã|s)."""
    rows = sac.with_mirrored(obs, self.mirror[0]) if omega_s else obs
    _, mean, *_, a_pi, log_prob = sac.policy_outputs(self.actor, rows, noise)
    q_pi = self.critic(obs, a_pi, training=False)
    loss = (alpha * log_prob - q_pi.min(0).values).mean()
    if omega_s:  # Eq. 7's f_sym of the deterministic actions, as a loss
      loss = loss - omega_s * sac.f_sym_of(torch.tanh(mean), self.mirror[1]).mean()
    return loss, log_prob
