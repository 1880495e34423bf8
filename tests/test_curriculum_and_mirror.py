"""Table 2 as data, the phase schedule, and the mirror maps Ψ_o, Ψ_a."""

import dataclasses

import numpy as np
import pytest

import biped_suite
from biped_suite import commands, curriculum, rewards, suite


def test_table_2_values():
  lp1, lp2, lp3 = curriculum.PAPER.phases
  assert [p.name for p in curriculum.PAPER.phases] == ['LP1', 'LP2', 'LP3']
  assert [p.end_step for p in curriculum.PAPER.phases] == [500_000, 3_000_000, 10_000_000]
  assert [p.omega_v_range for p in (lp1, lp2, lp3)] == [(0.0, 1.0), (0.0, 1.0), (0.0, 2.5)]
  assert lp1.weights == rewards.RewardWeights(0.06, 0.2, 0.0, 1.0, 1.0, 0.5)
  assert lp2.weights == lp3.weights == rewards.RewardWeights(0.2, 0.2, 0.15, 1.0, 1.0, 0.5)


def test_phase_at_and_scaling():
  phase = curriculum.PAPER.phase_at
  assert [phase(s).name for s in (0, 499_999, 500_000, 2_999_999, 3_000_000, 12_000_000)] == [
      'LP1', 'LP1', 'LP2', 'LP2', 'LP3', 'LP3']
  # Scaled to 1M steps: LP1 to 50k, LP2 to 300k.
  assert [phase(s, 1_000_000).name for s in (49_999, 50_000, 299_999, 300_000)] == [
      'LP1', 'LP2', 'LP2', 'LP3']
  with pytest.raises(ValueError):
    phase(-1)


def test_ablations_of_figure_13():
  without_lp1 = curriculum.PAPER.without('LP1')
  assert without_lp1.names == ('LP2', 'LP3') and without_lp1.phase_at(0).name == 'LP2'
  without_lp2 = curriculum.PAPER.without('LP2')
  assert without_lp2.phase_at(600_000).name == 'LP3'
  assert curriculum.PAPER.without('LP3').total_steps == 10_000_000
  fixed = curriculum.PAPER.with_omega_v_range((1.5, 2.5), ('LP1', 'LP2'))
  assert [p.omega_v_range for p in fixed.phases] == [(1.5, 2.5), (1.5, 2.5), (0.0, 2.5)]
  with pytest.raises(ValueError, match='LP4'):
    curriculum.PAPER.without('LP4')
  with pytest.raises(ValueError, match='low <= high'):
    curriculum.PAPER.with_omega_v_range((2.0, 1.0), ('LP1',))


def test_phase_end_steps_can_be_set():
  early = curriculum.PAPER.with_end_steps((150_000, 600_000, 3_000_000))
  assert [early.phase_at(s).name for s in (149_999, 150_000, 599_999, 600_000)] == [
      'LP1', 'LP2', 'LP2', 'LP3']
  assert early.total_steps == 3_000_000
  assert early.phases[2].weights == curriculum.PAPER.phases[2].weights
  with pytest.raises(ValueError, match='3 phases need 3 end steps'):
    curriculum.PAPER.with_end_steps((150_000, 600_000))
  for not_whole in (150_000.5, float('inf'), float('nan')):
    with pytest.raises(ValueError, match='whole steps'):
      curriculum.PAPER.with_end_steps((not_whole, 600_000, 3_000_000))
  with pytest.raises(ValueError, match='increasing'):
    curriculum.PAPER.with_end_steps((150_000, 3_000_000, 3_000_000))


def test_bad_curricula_and_weights_are_rejected():
  with pytest.raises(ValueError, match='increasing'):
    curriculum.Curriculum(curriculum.PAPER.phases[::-1])
  with pytest.raises(ValueError, match='at least one'):
    curriculum.Curriculum(())
  with pytest.raises(ValueError, match='omega_E'):
    rewards.RewardWeights(-0.1, 0.2, 0.0, 1.0, 1.0, 0.5)
  with pytest.raises(ValueError, match='C3'):
    rewards.RewardWeights(0.1, 0.2, 0.0, 1.0, 1.0, float('nan'))


def test_commands_validate_their_values():
  with pytest.raises(ValueError):
    commands.Constant(-1.0)
  with pytest.raises(ValueError, match='decrease'):
    commands.Schedule([(1.0, 0.0), (0.5, 2.5)])
  with pytest.raises(ValueError, match='low <= high'):
    commands.Uniform(2.0, 1.0)
  ramp = commands.Schedule([(1.0, 0.0), (1.6, 2.5)])
  assert [ramp(t) for t in (0.0, 1.0, 1.3, 1.6, 9.0)] == pytest.approx([0, 0, 1.25, 2.5, 2.5])


def test_uniform_command_with_a_low_share():
  def draws(command, n=4000, seed=0):
    random_state = np.random.RandomState(seed)
    values = []
    for _ in range(n):
      command.initialize_episode(random_state)
      values.append(command(0.0))
    return np.array(values)
  plain = draws(commands.Uniform(0.0, 2.5))
  assert 0.0 < plain.min() and plain.max() < 2.5 and abs(plain.mean() - 1.25) < 0.05
  # p = 0 draws exactly the paper's stream: one uniform number per episode.
  expected = np.random.RandomState(0).uniform(0.0, 2.5, size=4000)
  np.testing.assert_array_equal(plain, expected)
  mixed = draws(commands.Uniform(0.5, 2.5, low_probability=0.3))
  assert abs(np.mean(mixed == 0.5) - 0.3) < 0.03
  assert mixed.min() == 0.5 and mixed.max() < 2.5
  for bad in (-0.1, 1.5, float('nan')):
    with pytest.raises(ValueError, match='low_probability'):
      commands.Uniform(0.0, 1.0, low_probability=bad)


def test_uniform_command_with_switches_ramps_once_to_a_second_draw():
  random_state = np.random.RandomState(0)
  command = commands.Uniform(0.0, 2.5, switch_probability=0.5)
  switched = 0
  for _ in range(400):
    command.initialize_episode(random_state)
    times = np.arange(0.0, 10.0, 0.01)
    values = np.array([command(t) for t in times])
    assert values[0] == command.value and 0.0 <= values.min() and values.max() <= 2.5
    changing = np.flatnonzero(np.diff(values) != 0)
    if len(changing) == 0:
      continue
    switched += 1
    start, end = times[changing[0]], times[changing[-1] + 1]
    tick = 0.01  # the sampling interval above [s]
    latest_end = commands.SWITCH_WINDOW[1] + commands.RAMP_DURATION + tick
    assert commands.SWITCH_WINDOW[0] <= start and end <= latest_end
    assert end - start <= commands.RAMP_DURATION + tick + 1e-3  # one ramp, then constant
    assert np.all(np.diff(values[changing[0]:]) * np.sign(values[-1] - values[0]) >= 0)
  assert abs(switched / 400 - 0.5) < 0.08
  # Without switches the draws are those of the paper's stream (the test above), and a
  # switch share outside [0, 1] is refused.
  for bad in (-0.1, 1.5, float('nan')):
    with pytest.raises(ValueError, match='switch_probability'):
      commands.Uniform(0.0, 1.0, switch_probability=bad)


def test_the_train_task_switches_its_command_within_an_episode():
  env = suite.load('passive_biped', 'train', task_kwargs=dict(
      random=0, omega_v_range=(0.0, 2.5), command_switch_probability=1.0))
  env.reset()
  command = env.task.command
  assert command.switch_probability == 1.0
  assert command(commands.SWITCH_WINDOW[1] + commands.RAMP_DURATION) != command(0.0)
  # A phase brings its own share: Table 2's phases have none.
  env.task.set_phase(curriculum.PAPER.phases[2])
  env.reset()
  assert command.switch_probability == 0.0
  assert command(commands.SWITCH_WINDOW[1] + commands.RAMP_DURATION) == command(0.0)
  switching = curriculum.PAPER.with_command_switches(1.0, ('LP3',))
  env.task.set_phase(switching.phases[2])
  env.reset()
  assert command(commands.SWITCH_WINDOW[1] + commands.RAMP_DURATION) != command(0.0)


def test_low_command_shares_are_set_per_phase_and_by_the_train_task():
  shares = curriculum.PAPER.with_low_commands(0.5, curriculum.PAPER.names).with_low_commands(
      0.2, ('LP3',))
  assert [p.low_command_probability for p in shares.phases] == [0.5, 0.5, 0.2]
  assert [p.low_command_probability for p in curriculum.PAPER.phases] == [0.0] * 3
  for bad in (-0.1, 1.5, float('nan')):
    with pytest.raises(ValueError, match='low command probability'):
      curriculum.PAPER.with_low_commands(bad, ('LP3',))
  env = suite.load('passive_biped', 'train', task_kwargs=dict(random=0,
                                                               low_command_probability=1.0))
  env.reset()
  assert env.task.command.value == 0.0
  # A phase brings its own share, and the draws follow it.
  env.task.set_phase(dataclasses.replace(shares.phases[2], omega_v_range=(1.0, 2.0)))
  assert env.task.command.low_probability == 0.2
  random_state, values = np.random.RandomState(0), []
  for _ in range(400):
    env.task.command.initialize_episode(random_state)
    values.append(env.task.command.value)
  assert abs(np.mean(np.array(values) == 1.0) - 0.2) < 0.05


def test_start_speed_ranges_are_set_per_phase():
  starts = curriculum.PAPER.with_initial_speeds([0, np.float32(2.5)], ('LP3',))
  assert [p.initial_speed_range for p in starts.phases] == [None, None, (0.0, 2.5)]
  for bad, message in (((0.5, 0.1), 'low <= high'), ((0.0, float('inf')), 'finite'),
                       ((0.0, float('nan')), 'finite'), (('0', '2.5'), 'finite')):
    with pytest.raises(ValueError, match=message):
      curriculum.PAPER.with_initial_speeds(bad, ('LP3',))
  with pytest.raises(ValueError, match='no phases'):
    curriculum.PAPER.with_initial_speeds((0.0, 1.0), ('LP4',))


def test_command_switches_are_set_per_phase():
  switching = curriculum.PAPER.with_command_switches(0.3, ('LP2', 'LP3'))
  assert [p.command_switch_probability for p in switching.phases] == [0.0, 0.3, 0.3]
  assert [p.omega_v_range for p in switching.phases] == [
      p.omega_v_range for p in curriculum.PAPER.phases]
  for bad in (-0.1, 1.5, float('nan')):
    with pytest.raises(ValueError, match='command switch probability'):
      curriculum.PAPER.with_command_switches(bad, ('LP3',))
  with pytest.raises(ValueError, match='no phases'):
    curriculum.PAPER.with_command_switches(0.5, ('LP4',))


def test_mirror_maps_exchange_legs_and_are_involutions():
  state = np.arange(14.0)
  mirrored = biped_suite.mirror_observation(state)
  names = biped_suite.STATE_NAMES
  assert mirrored[names.index('h_r')] == state[names.index('h_l')]
  assert mirrored[names.index('phi_l_dot')] == state[names.index('phi_r_dot')]
  assert mirrored[names.index('d_r_dot')] == state[names.index('d_l_dot')]
  for shared in ('x_dot', 'theta', 'theta_dot', 'omega_v'):
    assert mirrored[names.index(shared)] == state[names.index(shared)]
  batch = np.random.RandomState(0).normal(size=(5, 14))
  np.testing.assert_array_equal(biped_suite.mirror_observation(
      biped_suite.mirror_observation(batch)), batch)
  actions = np.random.RandomState(1).uniform(-1, 1, (5, 2))
  np.testing.assert_array_equal(biped_suite.mirror_action(actions), actions[:, ::-1])
  np.testing.assert_array_equal(
      biped_suite.mirror_action(biped_suite.mirror_action(actions)), actions)
  with pytest.raises(ValueError, match='14'):
    biped_suite.mirror_observation(np.zeros(13))
  with pytest.raises(ValueError, match='2'):
    biped_suite.mirror_action(np.zeros(3))
