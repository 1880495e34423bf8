"""SAC: the update's arithmetic, the tanh correction, Polyak, f_sym, and learning a small task."""

import copy
import math

import numpy as np
import pytest
import torch

import biped_suite
from agents.learner import reference, sac
from agents.learner.flat_adam import Adam
from agents.learner.reference import f_sym, sample
from agents.learner.replay import Replay
from agents.learner.sac import SAC, Actor, Config

from balance import Balance

OBS, ACT = biped_suite.OBSERVATION_SIZE, biped_suite.ACTION_SIZE
MIRROR = (biped_suite.observation.MIRROR_OBSERVATION_PERMUTATION,
          biped_suite.observation.MIRROR_ACTION_PERMUTATION)


def batch(n=32, seed=0):
  g = torch.Generator().manual_seed(seed)
  return (torch.randn(n, OBS, generator=g), torch.rand(n, ACT, generator=g) * 2 - 1,
          torch.randn(n, generator=g), torch.randn(n, OBS, generator=g),
          (torch.rand(n, generator=g) > 0.3).float())


def gradients(agent, obs, action, reward, next_obs, discount):
  """`SAC.gradients` with noise drawn as `SAC.update` draws it."""
  omega_s = agent.symmetry_loss_weight
  noise = sac.draw_noise(agent, len(obs), omega_s)
  return agent.gradients(obs, action, reward, next_obs, discount, *noise, float(agent.alpha),
                         omega_s)


@pytest.mark.parametrize('symmetry_loss_weight, clamped, layer_norm', [
    (0.0, False, False), (0.15, False, False), (0.0, True, False), (0.15, True, False),
    (0.15, False, True)])
def test_hand_written_gradients_match_autograd(symmetry_loss_weight, clamped, layer_norm):
  torch.manual_seed(0)
  agent = SAC(OBS, ACT, Config(alpha=0.3, gamma=0.9, symmetry_loss_weight=symmetry_loss_weight,
                               critic_layer_norm=layer_norm), mirror=MIRROR)
  for _ in range(3):  # move off the initial weights
    agent.update(*batch(seed=5))
  if clamped:  # log σ of a_r far above LOG_STD_MAX: its clamp passes no gradient
    agent.actor.head.bias[2] = 10.0
  data = batch()
  torch.manual_seed(1)
  critic_loss, actor_loss, q, log_prob = gradients(agent, *data)
  expected = reference.losses(agent, *data, seed=1)
  torch.testing.assert_close(critic_loss, expected[0].detach(), rtol=1e-5, atol=1e-5)
  torch.testing.assert_close(actor_loss, expected[1].detach(), rtol=1e-5, atol=1e-5)
  torch.testing.assert_close(q, expected[2].detach())
  torch.testing.assert_close(log_prob, expected[3].detach(), rtol=1e-5, atol=1e-5)
  torch.testing.assert_close(agent.params.grad, expected[4], rtol=1e-4, atol=1e-6)


def test_a_layer_normed_critic_is_torchs_layer_norm_before_each_hidden_relu():
  torch.manual_seed(0)
  critic = sac.TwinQ(OBS, ACT, 8, layer_norm=True)
  inputs = torch.randn(5, OBS + ACT)
  for k in range(2):  # each of the twins, with torch's own modules
    x = inputs
    for i, (w, b) in enumerate(critic.layers):
      x = x @ w[k] + b[k]
      if i < len(critic.layers) - 1:
        x = torch.relu(torch.nn.functional.layer_norm(x, x.shape[-1:], eps=sac.LAYER_NORM_EPS))
    torch.testing.assert_close(critic(inputs[:, :OBS], inputs[:, OBS:])[k], x.squeeze(-1))
  plain = sac.TwinQ(OBS, ACT, 8)
  assert [p.shape for p in plain.parameters()] == [p.shape for p in critic.parameters()]


def test_adam_matches_torch_adam_per_section():
  torch.manual_seed(0)
  params = torch.randn(50)
  references = [p.clone().requires_grad_(True) for p in params.split([20, 10, 20])]
  ours = Adam(params, [(20, 1e-2), (10, 3e-3), (20, 1e-2)])
  theirs = torch.optim.Adam([{'params': references[0], 'lr': 1e-2},
                             {'params': references[1], 'lr': 3e-3},
                             {'params': references[2], 'lr': 1e-2}])
  for _ in range(5):
    grad = torch.randn(50)
    ours.step(grad)
    for expected, part in zip(references, grad.split([20, 10, 20])):
      expected.grad = part.clone()
    theirs.step()
  torch.testing.assert_close(params, torch.cat(references).detach())
  assert ours.steps == 5


def test_adam_refuses_sections_that_do_not_cover_the_parameters():
  with pytest.raises(ValueError, match='do not cover'):
    Adam(torch.zeros(50), [(20, 1e-2), (10, 3e-3)])


@pytest.mark.parametrize('hidden', [1, 100])
def test_actor_parameter_count_matches_a_built_actor(hidden):
  actor = Actor(OBS, ACT, hidden)
  assert Actor.parameter_count(OBS, ACT, hidden) == sum(p.numel() for p in actor.parameters())


def test_discount_zero_drops_the_bootstrap():
  torch.manual_seed(0)
  agent = SAC(OBS, ACT)
  obs, action, reward, next_obs, _ = batch()
  loss, _, q, _ = gradients(agent, obs, action, reward, next_obs, torch.zeros(len(obs)))
  torch.testing.assert_close(loss, ((q - reward)**2).mean(1).sum())


def test_tanh_correction_is_log_of_the_jacobian_and_stays_finite_in_saturation():
  u = torch.tensor([-9.0, -0.7, 0.0, 0.3, 4.0, 9.0], dtype=torch.float64)
  h = 1e-6
  dadu = (torch.tanh(u + h) - torch.tanh(u - h)) / (2 * h)   # numeric Jacobian of tanh
  moderate = u.abs() < 5  # where the difference quotient keeps its digits
  torch.testing.assert_close(sac.log_one_minus_tanh_squared(u)[moderate],
                             torch.log(dadu)[moderate], rtol=1e-6, atol=1e-6)
  torch.testing.assert_close(sac.log_one_minus_tanh_squared(u), torch.log(1 - torch.tanh(u)**2))
  far = torch.tensor([-30.0, 30.0])  # float32: tanh(u)² rounds to 1, log(0) = −inf
  assert torch.isinf(torch.log(1 - torch.tanh(far)**2)).all()
  torch.testing.assert_close(sac.log_one_minus_tanh_squared(far),
                             2 * (math.log(2.0) - far.abs()))


def test_polyak_update_moves_targets_by_tau():
  torch.manual_seed(0)
  agent = SAC(OBS, ACT, Config(tau=0.1))
  before = [p.detach().clone() for p in agent.critic_target.parameters()]
  agent.update(*batch())
  for old, target, online in zip(before, agent.critic_target.parameters(),
                                 agent.critic.parameters()):
    torch.testing.assert_close(target, 0.9 * old + 0.1 * online)


def test_the_evaluated_actor_is_a_polyak_average_that_learning_does_not_use():
  data = batch()
  runs = {}
  for rate in (0.0, 0.25):
    torch.manual_seed(0)
    agent = SAC(OBS, ACT, Config(actor_average_rate=rate))
    if rate == 0:
      assert agent.evaluated_actor is agent.actor and 'actor_average' not in agent.state_dict()
    start = agent.actor_parameters.clone()
    averages = [start]
    for _ in range(2):
      torch.manual_seed(1)
      agent.update(*data)
      averages.append((1 - rate) * averages[-1] + rate * agent.actor_parameters)
    runs[rate] = agent
  plain, averaged = runs[0.0], runs[0.25]
  assert torch.equal(plain.params.data, averaged.params.data)  # the same learning
  average = torch.cat([p.reshape(-1) for p in averaged.evaluated_actor.parameters()])
  torch.testing.assert_close(average, averages[-1])
  assert not torch.equal(average, averaged.actor_parameters)


def test_a_restored_average_continues_and_a_state_without_one_starts_it_at_the_actor():
  torch.manual_seed(0)
  config = Config(actor_average_rate=0.1)
  original = SAC(OBS, ACT, config)
  for _ in range(3):
    original.update(*batch())
  restored = SAC(OBS, ACT, config)
  restored.load_state_dict(copy.deepcopy(original.state_dict()))
  for agent in (original, restored):
    torch.manual_seed(1)
    agent.update(*batch())
  assert torch.equal(original.average_params.data, restored.average_params.data)
  state = original.state_dict()
  del state['actor_average']  # as from a run without the average (--init_from)
  fresh = SAC(OBS, ACT, config)
  fresh.load_state_dict(state)
  assert torch.equal(fresh.average_params.data, original.actor_parameters)


@pytest.mark.parametrize('rate', [-0.1, 1.5, float('nan')])
def test_an_average_rate_outside_zero_to_one_is_refused(rate):
  with pytest.raises(ValueError, match=r'actor_average_rate must be in \[0, 1\]'):
    SAC(OBS, ACT, Config(actor_average_rate=rate))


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
  torch.testing.assert_close(f_sym(symmetric.actor, obs, *MIRROR), torch.zeros(64), atol=1e-6,
                             rtol=0)
  torch.manual_seed(0)
  plain = SAC(OBS, ACT, mirror=MIRROR)
  assert torch.all(f_sym(plain.actor, obs, *MIRROR) < 0)


def test_symmetry_loss_needs_the_mirror_maps():
  with pytest.raises(ValueError, match='mirror'):
    SAC(OBS, ACT, Config(symmetry_loss_weight=0.1))


def evaluate(agent, env, episodes=5):
  returns = []
  for _ in range(episodes):
    time_step, total = env.reset(), 0.0
    while not time_step.last():
      obs = torch.as_tensor(time_step.observation, dtype=torch.float32)[None]
      with torch.no_grad():
        time_step = env.step(agent.actor(obs)[0].numpy())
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
    action = torch.rand(1) * 2 - 1 if step < 500 else sample(agent.actor, obs[None])[0]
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


def test_replay_sample_keeps_each_transitions_fields_together():
  replay = Replay(50, 3, 2)
  for i in range(50):
    replay.add(torch.full((3,), i), torch.full((2,), -i), float(i), torch.full((3,), i + 0.5),
               float(i % 2))
  obs, action, reward, next_obs, discount = replay.sample(64, torch.Generator().manual_seed(0))
  assert obs.shape == (64, 3) and action.shape == (64, 2) and reward.shape == (64,)
  assert next_obs.shape == (64, 3) and discount.shape == (64,)
  row = reward[:, None]
  assert torch.equal(obs, row.expand(-1, 3)) and torch.equal(action, -row.expand(-1, 2))
  assert torch.equal(next_obs, row.expand(-1, 3) + 0.5) and torch.equal(discount, reward % 2)


@pytest.mark.parametrize('added', [2, 5, 6])  # filling, full with the cursor inside, full at 0
def test_replay_load_recent_keeps_the_newest_transitions_in_order(added):
  source = Replay(3, 1, 1)
  for i in range(added):
    source.add(torch.tensor([i]), torch.tensor([0.0]), float(i), torch.tensor([i + 1]), 1.0)
  newest = list(range(added))[-3:]
  for capacity in (2, 5):
    target = Replay(capacity, 1, 1)
    target.load_recent(source.state_dict())
    kept = newest[-capacity:]
    assert len(target) == len(kept)
    assert target.reward[:len(kept)].tolist() == [float(i) for i in kept]
    target.add(torch.tensor([9]), torch.tensor([0.0]), 9.0, torch.tensor([10]), 1.0)
    expected = (kept + [9])[-capacity:]
    assert sorted(target.reward[:len(target)].tolist()) == sorted(float(i) for i in expected)


@pytest.mark.parametrize('autotune', [False, True])
def test_a_restored_agent_continues_exactly_as_the_original(autotune):
  torch.manual_seed(0)
  config = Config(autotune=autotune)
  original = SAC(OBS, ACT, config)
  for _ in range(3):
    original.update(*batch())
  state = original.state_dict()
  expected = {'actor', 'critic', 'critic_target', 'optimizer', 'log_alpha'}
  assert set(state) == expected | ({'alpha_optimizer'} if autotune else set())
  restored = SAC(OBS, ACT, config)
  restored.load_state_dict(copy.deepcopy(state))
  data = batch()
  for agent in (original, restored):
    torch.manual_seed(1)
    agent.update(*data)
  assert torch.equal(original.params.data, restored.params.data)
  assert torch.equal(original.target_params.data, restored.target_params.data)
  assert torch.equal(original.log_alpha, restored.log_alpha)


def n_step_replay(capacity, n_step, gamma, transitions):
  """A replay of 1-D observations s = the index of each (reward, discount, last) added."""
  replay = Replay(capacity, 1, 1, n_step=n_step, gamma=gamma)
  for i, (reward, discount, last) in enumerate(transitions):
    replay.add(torch.tensor([float(i)]), torch.tensor([0.0]), reward, torch.tensor([i + 1.0]),
               discount, last)
  return replay


def sampled_by_obs(replay, batch=400):
  """{s: (reward, next s, discount)} of a large batch."""
  obs, _, reward, next_obs, discount = replay.sample(batch, torch.Generator().manual_seed(0))
  return {int(o): (float(r), float(n), float(d))
          for o, r, n, d in zip(obs[:, 0], reward, next_obs[:, 0], discount)}


def test_n_step_returns_stop_at_an_episode_end_and_at_the_newest_transition():
  # A falls at its third step; B ends at the time limit; C is under way (its second the newest).
  transitions = [(1, 1, False), (2, 1, False), (4, 0, True),   # A
                 (8, 1, False), (16, 1, True),                 # B
                 (32, 1, False), (64, 1, False)]               # C
  got = sampled_by_obs(n_step_replay(10, 3, 0.5, transitions))
  assert got == {0: (1 + 0.5 * 2 + 0.25 * 4, 3, 0.0),   # three summed; the fall: no bootstrap
                 1: (2 + 0.5 * 4, 3, 0.0), 2: (4, 3, 0.0),
                 3: (8 + 0.5 * 16, 5, 0.5),             # two summed: bootstraps after γ²
                 4: (16, 5, 1.0),                       # the time limit: after γ
                 5: (32 + 0.5 * 64, 7, 0.5), 6: (64, 7, 1.0)}


def test_n_step_returns_follow_the_ring_past_its_end():
  # Six added to a ring of four: it holds s = 2, 3, 4, 5, and s = 3's followers wrap around.
  got = sampled_by_obs(n_step_replay(4, 3, 0.5, [(1.0, 1.0, False)] * 6))
  assert got == {2: (1.75, 5, 0.25), 3: (1.75, 6, 0.25), 4: (1.5, 6, 0.5), 5: (1.0, 6, 1.0)}


def test_one_step_samples_are_the_drawn_transitions_and_n_step_draws_the_same_rows():
  transitions = [(float(i), 1.0, i % 4 == 3) for i in range(12)]
  one = n_step_replay(12, 1, 0.9, transitions).sample(64, torch.Generator().manual_seed(3))
  three = n_step_replay(12, 3, 0.9, transitions).sample(64, torch.Generator().manual_seed(3))
  assert torch.equal(one[0], three[0]) and torch.equal(one[1], three[1])  # the same draws
  assert torch.equal(one[2], one[0][:, 0]) and torch.equal(one[4], torch.ones(64))
  with pytest.raises(ValueError, match='n_step'):
    Replay(4, 1, 1, n_step=0)
