"""SAC: the update's arithmetic, the tanh correction, Polyak, f_sym, and learning a small task."""

import math

import numpy as np
import pytest
import torch

import biped_suite
from agents.replay import Replay
from agents.sac import SAC, Config, squashed_log_prob
from balance import Balance

OBS, ACT = biped_suite.OBSERVATION_SIZE, biped_suite.ACTION_SIZE
MIRROR = (biped_suite.observation.MIRROR_OBSERVATION_PERMUTATION,
          biped_suite.observation.MIRROR_ACTION_PERMUTATION)


def batch(n=32, seed=0):
  g = torch.Generator().manual_seed(seed)
  return (torch.randn(n, OBS, generator=g), torch.rand(n, ACT, generator=g) * 2 - 1,
          torch.randn(n, generator=g), torch.randn(n, OBS, generator=g),
          (torch.rand(n, generator=g) > 0.3).float())


def test_losses_match_the_soft_bellman_target_and_the_entropy_term():
  torch.manual_seed(0)
  agent = SAC(OBS, ACT, Config(alpha=0.3, gamma=0.9))
  obs, action, reward, next_obs, discount = batch()
  torch.manual_seed(1)
  critic_loss, actor_loss, q, log_prob = agent.losses(obs, action, reward, next_obs, discount)

  # The same quantities written out, with the same noise draw.
  torch.manual_seed(1)
  mean, log_std = agent.actor.distribution(torch.cat([obs, next_obs]))
  u = mean + log_std.exp() * torch.randn_like(mean)
  a = torch.tanh(u)
  normal = torch.distributions.Normal(mean, log_std.exp())
  logp = (normal.log_prob(u) - torch.log(1 - a**2)).sum(-1)
  n = len(obs)

  def q_values(net, s, act):
    return torch.stack([net(s, act)[i] for i in range(2)])
  with torch.no_grad():
    target = reward + 0.9 * discount * (
        q_values(agent.critic_target, next_obs, a[n:]).min(0).values - 0.3 * logp[n:])
  expected_q = q_values(agent.critic, obs, action)
  expected_critic = sum(((expected_q[i] - target)**2).mean() for i in range(2))
  expected_actor = (0.3 * logp[:n] - q_values(agent.critic, obs, a[:n]).min(0).values).mean()
  torch.testing.assert_close(critic_loss, expected_critic, rtol=1e-4, atol=1e-4)
  torch.testing.assert_close(actor_loss, expected_actor, rtol=1e-4, atol=1e-4)
  torch.testing.assert_close(log_prob, logp[:n], rtol=1e-4, atol=1e-4)
  torch.testing.assert_close(q, expected_q)


def test_discount_zero_drops_the_bootstrap():
  torch.manual_seed(0)
  agent = SAC(OBS, ACT)
  obs, action, reward, next_obs, _ = batch()
  torch.manual_seed(2)
  loss, _, q, _ = agent.losses(obs, action, reward, next_obs, torch.zeros(len(obs)))
  torch.testing.assert_close(loss, ((q - reward)**2).mean(1).sum())


def test_tanh_log_prob_matches_a_numeric_change_of_variables():
  mean = torch.tensor([[0.3, -1.2]], dtype=torch.float64)
  log_std = torch.tensor([[-0.5, 0.4]], dtype=torch.float64)
  u = torch.tensor([[4.0, -0.7]], dtype=torch.float64)
  h = 1e-6
  dadu = (torch.tanh(u + h) - torch.tanh(u - h)) / (2 * h)   # numeric Jacobian of tanh
  gaussian = (-0.5 * ((u - mean) / log_std.exp())**2 - log_std - 0.5 * math.log(2 * math.pi))
  numeric = (gaussian - torch.log(dadu)).sum(-1)
  torch.testing.assert_close(squashed_log_prob(u, mean, log_std), numeric, rtol=1e-6, atol=1e-6)


def test_polyak_update_moves_targets_by_tau():
  torch.manual_seed(0)
  agent = SAC(OBS, ACT, Config(tau=0.1))
  before = [p.detach().clone() for p in agent.critic_target.parameters()]
  agent.update(*batch())
  for old, target, online in zip(before, agent.critic_target.parameters(),
                                 agent.critic.parameters()):
    torch.testing.assert_close(target, 0.9 * old + 0.1 * online)


def test_autotuned_alpha_moves_and_fixed_alpha_stays():
  torch.manual_seed(0)
  fixed, tuned = SAC(OBS, ACT), SAC(OBS, ACT, Config(autotune=True))
  for _ in range(3):
    fixed.update(*batch())
    tuned.update(*batch())
  assert float(fixed.alpha) == pytest.approx(0.2)
  assert float(tuned.alpha) != pytest.approx(0.2)


def mirror_symmetric_agent():
  """An actor with π(Ψ_o s) = Ψ_a π(s) by construction (mirrored halves of each layer)."""
  torch.manual_seed(0)
  agent = SAC(OBS, ACT, mirror=MIRROR)
  half = agent.config.hidden // 2
  perm = torch.as_tensor(MIRROR[0])
  first, second = agent.actor.trunk[0], agent.actor.trunk[2]
  head = agent.actor.head
  with torch.no_grad():
    w = first.weight[:half].clone()
    first.weight[half:] = w[:, torch.argsort(perm)]   # h_b(s) = h_a(Ψ_o s)
    first.bias[half:] = first.bias[:half]
    a, b = second.weight[:half, :half].clone(), second.weight[:half, half:].clone()
    second.weight[half:, :half], second.weight[half:, half:] = b, a
    second.bias[half:] = second.bias[:half]
    c, d = head.weight[0, :half].clone(), head.weight[0, half:].clone()
    head.weight[1, :half], head.weight[1, half:] = d, c   # mean_l mirrors mean_r
    head.bias[1] = head.bias[0]
  return agent


def test_f_sym_is_zero_for_a_mirror_symmetric_policy_and_negative_otherwise():
  obs = batch(64)[0]
  symmetric = mirror_symmetric_agent()
  torch.testing.assert_close(symmetric.f_sym(obs), torch.zeros(64), atol=1e-6, rtol=0)
  torch.manual_seed(0)
  plain = SAC(OBS, ACT, mirror=MIRROR)
  assert torch.all(plain.f_sym(obs) < 0)


def test_symmetry_loss_adds_the_mirror_deviation_to_the_actor_loss():
  torch.manual_seed(0)
  agent = SAC(OBS, ACT, Config(symmetry_loss_weight=0.15), mirror=MIRROR)
  data = batch()
  torch.manual_seed(3)
  with_loss = agent.losses(*data)[1]
  agent.symmetry_loss_weight = 0.0
  torch.manual_seed(3)
  without = agent.losses(*data)[1]
  torch.testing.assert_close(with_loss - without, -0.15 * agent.f_sym(data[0]).mean())
  with pytest.raises(ValueError, match='mirror'):
    SAC(OBS, ACT, Config(symmetry_loss_weight=0.1))


def evaluate(agent, env, episodes=5):
  returns = []
  for _ in range(episodes):
    time_step, total = env.reset(), 0.0
    while not time_step.last():
      obs = torch.as_tensor(time_step.observation, dtype=torch.float32)[None]
      time_step = env.step(agent.act(obs, deterministic=True)[0].numpy())
      total += time_step.reward
    returns.append(total)
  return float(np.mean(returns))


def test_sac_learns_to_balance_a_pendulum():
  torch.manual_seed(0)
  env, eval_env = Balance(seed=0), Balance(seed=1)
  agent = SAC(2, 1)
  replay = Replay(10_000, 2, 1)
  before = evaluate(agent, eval_env)
  time_step = env.reset()
  obs = torch.as_tensor(time_step.observation, dtype=torch.float32)
  for step in range(2000):
    action = torch.rand(1) * 2 - 1 if step < 500 else agent.act(obs[None])[0]
    time_step = env.step(action.numpy())
    next_obs = torch.as_tensor(time_step.observation, dtype=torch.float32)
    replay.add(obs, action, time_step.reward, next_obs, time_step.discount)
    obs = next_obs
    if step >= 500:
      agent.update(*replay.sample(256))
    if time_step.last():
      obs = torch.as_tensor(env.reset().observation, dtype=torch.float32)
  after = evaluate(agent, eval_env)
  assert before < 50          # an untrained policy falls within a second or two
  assert after > 150          # of at most 200: balanced for (nearly) the whole episode


def test_replay_keeps_the_most_recent_transitions_and_rejects_bad_use():
  replay = Replay(3, 1, 1)
  with pytest.raises(ValueError, match='empty'):
    replay.sample(2)
  for i in range(5):
    replay.add(torch.tensor([i]), torch.tensor([0.0]), float(i), torch.tensor([i + 1]), 1.0)
  assert len(replay) == 3
  assert sorted(replay.reward.tolist()) == [2.0, 3.0, 4.0]
  restored = Replay(3, 1, 1)
  restored.load_state_dict(replay.state_dict())
  assert restored.reward.tolist() == replay.reward.tolist() and restored.cursor == replay.cursor
  with pytest.raises(ValueError, match='capacity'):
    Replay(4, 1, 1).load_state_dict(replay.state_dict())
  with pytest.raises(ValueError):
    Replay(0, 1, 1)
