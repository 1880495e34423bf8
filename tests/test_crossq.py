"""CrossQ's critics: batch renormalisation against its definition, the update against the
losses written out, and a run with them resumed exactly."""

import copy
import math

import pytest
import torch

import biped_suite
from agents.learner import crossq, sac
from agents.learner.actor_worker import Updates
from agents.learner.crossq import BatchRenorm, CrossQ
from agents.learner.sac import Config
from agents.records import checkpoint
from agents.training import loop, options

OBS, ACT = biped_suite.OBSERVATION_SIZE, biped_suite.ACTION_SIZE
MIRROR = (biped_suite.observation.MIRROR_OBSERVATION_PERMUTATION,
          biped_suite.observation.MIRROR_ACTION_PERMUTATION)


def renorm(features=6):
  torch.manual_seed(0)
  norm = BatchRenorm(features)
  with torch.no_grad():
    norm.scale.uniform_(0.5, 1.5)
    norm.shift.uniform_(-1, 1)
  return norm


def test_in_its_warm_up_it_is_torchs_batch_norm_per_twin_with_its_running_statistics():
  norm = renorm()
  x = torch.randn(2, 32, 6) * 3 + 1
  out = norm(x, training=True)
  for k in range(2):
    mean, var = torch.zeros(6), torch.ones(6)
    expected = torch.nn.functional.batch_norm(
        x[k], mean, var, norm.scale[k, 0], norm.shift[k, 0], training=True,
        momentum=crossq.MOMENTUM, eps=crossq.EPS)
    torch.testing.assert_close(out[k], expected)
    torch.testing.assert_close(norm.running_mean[k, 0], mean)
    torch.testing.assert_close(norm.running_var[k, 0], var)
  assert int(norm.passes) == 1


def test_evaluation_uses_the_running_statistics_and_leaves_them():
  norm = renorm()
  norm.running_mean.fill_(0.5)
  norm.running_var.fill_(4.0)
  x = torch.randn(2, 8, 6)
  out = norm(x, training=False)
  torch.testing.assert_close(out, (x - 0.5) / (4.0 + crossq.EPS)**0.5 * norm.scale + norm.shift)
  assert float(norm.running_mean.mean()) == 0.5 and int(norm.passes) == 0


def test_after_its_warm_up_it_normalises_by_the_running_statistics_within_the_clamps():
  norm = renorm()
  x = torch.randn(2, 64, 6) * 2 + 3
  var, mean = torch.var_mean(x, dim=1, keepdim=True, correction=0)
  norm.passes.fill_(crossq.WARMUP_UPDATES)
  norm.running_mean.copy_(mean + 0.1)
  norm.running_var.copy_(var * 1.2)
  out = norm(x, training=True)  # r and d within their clamps: the running statistics' output
  expected = (x - (mean + 0.1)) / (var * 1.2 + crossq.EPS).sqrt() * norm.scale + norm.shift
  torch.testing.assert_close(out, expected)
  # Running σ far below the batch's: r clamps at R_MAX, d at D_MAX.
  norm.running_mean.copy_(mean - 100.0)
  norm.running_var.fill_(1e-4)
  out = norm(x, training=True)
  batch = (x - mean) / (var + crossq.EPS).sqrt()
  torch.testing.assert_close(out, (batch * crossq.R_MAX + crossq.D_MAX) * norm.scale + norm.shift)


def log_sech_squared(u):
  """log(1 − tanh²u), the tanh's log-Jacobian, in its stable form."""
  return -2 * (u.abs() + torch.log1p(torch.exp(-2 * u.abs())) - math.log(2))


def test_after_its_warm_up_r_and_d_are_constants_of_the_gradient():
  norm = renorm()
  x = (torch.randn(2, 64, 6) * 2 + 3).requires_grad_(True)
  var, mean = torch.var_mean(x.detach(), dim=1, keepdim=True, correction=0)
  norm.passes.fill_(crossq.WARMUP_UPDATES)
  norm.running_mean.copy_(mean + 0.1)
  norm.running_var.copy_(var * 1.2)
  running_mean, running_std = norm.running_mean.clone(), (norm.running_var + crossq.EPS).sqrt()
  upstream = torch.randn(2, 64, 6)
  (norm(x, training=True) * upstream).sum().backward()
  # Ioffe's definition, with r and d computed aside as constants.
  y = x.detach().clone().requires_grad_(True)
  var, mean = torch.var_mean(y, dim=1, keepdim=True, correction=0)
  std = (var + crossq.EPS).sqrt()
  r, d = (std / running_std).detach(), ((mean - running_mean) / running_std).detach()
  (((y - mean) / std * r + d) * norm.scale + norm.shift).mul(upstream).sum().backward()
  torch.testing.assert_close(x.grad, y.grad)


def test_the_critics_are_a_norm_before_each_layer_and_relu_between():
  torch.manual_seed(0)
  critic = crossq.RenormTwinQ(OBS, ACT, 8)
  obs, action = torch.randn(16, OBS), torch.rand(16, ACT) * 2 - 1
  q = critic(obs, action, training=True)
  for k in range(2):  # each twin with torch's batch norm, in the warm-up
    x = torch.cat([obs, action], dim=-1)
    for i, (norm, w, b) in enumerate(zip(critic.norms, critic.weights, critic.biases)):
      x = torch.nn.functional.batch_norm(x, None, None, norm.scale[k, 0], norm.shift[k, 0],
                                         training=True, eps=crossq.EPS)
      x = x @ w[k] + b[k]
      if i < 2:
        x = torch.relu(x)
    torch.testing.assert_close(q[k], x.squeeze(-1))
  assert [int(n.passes) for n in critic.norms] == [1, 1, 1]
  critic(obs, action)  # an evaluation pass updates nothing
  assert [int(n.passes) for n in critic.norms] == [1, 1, 1]


@pytest.mark.parametrize('omega_s', [0.0, 0.15])
def test_the_update_is_the_losses_written_out(omega_s):
  torch.manual_seed(0)
  agent = CrossQ(OBS, ACT, Config(alpha=0.3, gamma=0.9, symmetry_loss_weight=omega_s),
                 mirror=MIRROR)
  g = torch.Generator().manual_seed(1)
  obs, next_obs = torch.randn(32, OBS, generator=g), torch.randn(32, OBS, generator=g)
  action = torch.rand(32, ACT, generator=g) * 2 - 1
  reward, discount = torch.randn(32, generator=g), (torch.rand(32, generator=g) > 0.3).float()
  noise, next_noise = sac.draw_noise(agent, 32, omega_s)
  actor = copy.deepcopy(agent.actor).requires_grad_(True)
  critic = copy.deepcopy(agent.critic).requires_grad_(True)

  # Written out: the TD target from the same critics' training pass, held constant.
  with torch.no_grad():
    mean, log_std = actor.distribution(next_obs)
    u = mean + log_std.exp() * next_noise
    next_action = torch.tanh(u)
    next_log_prob = (torch.distributions.Normal(mean, log_std.exp()).log_prob(u)
                     - log_sech_squared(u)).sum(-1)
  q_both = critic(torch.cat([obs, next_obs]), torch.cat([action, next_action]), training=True)
  q = q_both[:, :32]
  # The actor's loss holds the critics fixed, at the running statistics of this training pass.
  frozen = copy.deepcopy(critic).requires_grad_(False)
  target = (reward + 0.9 * discount * (q_both[:, 32:].min(0).values - 0.3 * next_log_prob)
            ).detach()
  critic_loss = ((q - target)**2).mean(1).sum()
  rows = torch.cat([obs, obs[:, MIRROR[0]]]) if omega_s else obs
  mean, log_std = actor.distribution(rows)
  u = mean[:32] + log_std[:32].exp() * noise
  a = torch.tanh(u)
  log_prob = (torch.distributions.Normal(mean[:32], log_std[:32].exp()).log_prob(u)
              - log_sech_squared(u)).sum(-1)
  actor_loss = (0.3 * log_prob - frozen(obs, a, training=False).min(0).values).mean()
  if omega_s:
    det = torch.tanh(mean)
    actor_loss = actor_loss + omega_s * ((det[:32] - det[32:, MIRROR[1]])**2).sum(-1).mean()
  (critic_loss + actor_loss).backward()
  expected = torch.cat([p.grad.reshape(-1)
                        for p in [*actor.parameters(), *critic.parameters()]])

  losses = agent.gradients(obs, action, reward, next_obs, discount, noise, next_noise, 0.3,
                           omega_s)
  torch.testing.assert_close(losses[0], critic_loss.detach(), rtol=1e-5, atol=1e-5)
  torch.testing.assert_close(losses[1], actor_loss.detach(), rtol=1e-4, atol=1e-4)
  torch.testing.assert_close(agent.params.grad, expected, rtol=1e-3, atol=1e-5)
  # One training pass updated the running statistics, as the written-out one did.
  for ours, theirs in zip(agent.critic.buffers(), critic.buffers()):
    torch.testing.assert_close(ours, theirs)
  before = agent.target_params.data.clone()
  agent.step(*losses)
  assert torch.equal(agent.target_params.data, before)  # no target critics to average


def run(workdir, total_steps, resume=False):
  return loop.train(options.RunOptions(**{
      **options.PAPER, 'workdir': str(workdir), 'total_steps': total_steps, 'resume': resume,
      'learning_starts': 100, 'checkpoint_every': 150, 'eval_every': 10**9,
      'replay_size': 5000, 'gate': False, 'crossq': True, 'symmetry': 'loss',
      'actor_gradients': 'process'}))


def test_a_crossq_run_resumed_is_the_run_straight(tmp_path):
  straight = run(tmp_path / 'straight', 500)
  # The first run ends where an episode of the straight one ended, as a checkpoint does.
  with open(tmp_path / 'straight' / 'log.csv') as f:
    ends = [int(line.split(',')[0]) for line in f.read().splitlines()[1:]]
  end = next(step for step in ends if step > 150)
  assert end < 500
  run(tmp_path / 'resumed', end)
  resumed = run(tmp_path / 'resumed', 500, resume=True)
  assert isinstance(straight, CrossQ) and isinstance(resumed, CrossQ)
  for a, b in zip(straight.critic.state_dict().values(), resumed.critic.state_dict().values()):
    assert torch.equal(a, b)
  assert torch.equal(straight.params.data, resumed.params.data)
  saved = checkpoint.load(str(tmp_path / 'resumed' / checkpoint.CHECKPOINT))
  assert int(saved['agent']['critic']['norms.1.passes']) == 500 - 100 + 1


def test_its_update_does_not_split_over_an_actor_worker():
  agent = CrossQ(OBS, ACT, Config(), mirror=MIRROR)
  with pytest.raises(ValueError, match='runs in one process'):
    Updates(agent, worker=object())


def test_crossq_refuses_layer_normed_critics(tmp_path):
  with pytest.raises(ValueError, match='crossq normalises its critics by batch'):
    options.RunOptions(workdir=str(tmp_path), crossq=True, critic_layer_norm=True)
