"""The composer environment: observations, reward terms, energy, episodes, bad input."""

import logging

from dm_control import composer
import dm_env
import numpy as np
import pytest

import biped_suite
from biped_suite import arenas, checks, commands, curriculum, signals, suite, tasks, trace, walker

PREFIX = 'passive_biped/'


@pytest.fixture
def env():
  environment = suite.load('passive_biped', 'walk', task_kwargs={'random': 0})
  environment.reset()
  yield environment
  environment.close()


def test_observation_is_s_t_in_the_papers_order(env):
  time_step = env.reset()
  names = [biped_suite.observation.key_name(k) for k in time_step.observation]
  assert names == list(biped_suite.STATE_NAMES)
  assert all(v.shape == (1,) for v in time_step.observation.values())
  state = biped_suite.flatten(time_step.observation)
  assert state.shape == (14,)
  np.testing.assert_array_equal(state, np.concatenate(list(time_step.observation.values())))
  # Initial state: legs split ±0.2 rad, at rest, ω_v = 0.
  assert state[7] == pytest.approx(0.2) and state[9] == pytest.approx(-0.2)
  assert state[13] == 0.0
  spec = env.observation_spec()
  assert list(spec) == list(time_step.observation)


def test_a_task_takes_a_walker_and_an_arena_and_enables_its_proprioception():
  biped = walker.PassiveBiped(hip_spring='leg_to_leg', k_hip=12.5)
  proprioception = biped.observables.proprioception
  assert not any(item.enabled for item in proprioception)  # until a task enables them
  arena = arenas.SteppedTerrain(step_height=0.004)
  task = tasks.Locomotion(commands.Constant(1.0), walker=biped, arena=arena)
  assert task.walker is biped and task.arena is arena
  assert all(item.enabled for item in proprioception)
  assert list(task.observables.values())[:-1] == proprioception
  env = composer.Environment(task, random_state=0)
  state = biped_suite.flatten(env.reset().observation)
  assert state[biped_suite.OMEGA_V] == 1.0
  spring = env.physics.model.name2id(PREFIX + 'hip_spring', 'tendon')
  assert env.physics.model.tendon_stiffness[spring] == 12.5


def test_flatten_rejects_incomplete_observations():
  with pytest.raises(ValueError, match='lacks'):
    biped_suite.flatten({'x_dot': np.zeros(1)})
  full = {name: np.zeros(1) for name in biped_suite.STATE_NAMES}
  full['theta'] = np.zeros(2)
  with pytest.raises(ValueError, match='scalar'):
    biped_suite.flatten(full)


def test_observables_read_the_named_joints(env):
  physics = env.physics
  env.step(np.array([0.5, -0.3]))
  state = biped_suite.flatten(env.step(np.array([0.5, -0.3])).observation)
  qpos, qvel = physics.named.data.qpos, physics.named.data.qvel
  expected = [qvel[PREFIX + 'root_x'], qpos[PREFIX + 'root_pitch'], qvel[PREFIX + 'root_pitch'],
              qpos[PREFIX + 'thigh_slide_r'], qvel[PREFIX + 'thigh_slide_r'],
              qpos[PREFIX + 'thigh_slide_l'], qvel[PREFIX + 'thigh_slide_l'],
              qpos[PREFIX + 'hip_r'], qvel[PREFIX + 'hip_r'], qpos[PREFIX + 'hip_l'],
              qvel[PREFIX + 'hip_l'], qvel[PREFIX + 'contraction_r'],
              qvel[PREFIX + 'contraction_l'], [0.0]]
  np.testing.assert_allclose(state, np.concatenate(expected))


def _set_velocities_and_reward(env, x_dot, phi_r_dot, phi_l_dot, energy_change):
  """The task's reward for a hand-set state with a given E_t − E_{t−1}."""
  physics, task = env.physics, env.task
  physics.named.data.qvel[PREFIX + 'root_x'] = x_dot
  physics.named.data.qvel[PREFIX + 'hip_r'] = phi_r_dot
  physics.named.data.qvel[PREFIX + 'hip_l'] = phi_l_dot
  task.last_energy_change = energy_change
  return task.get_reward(physics)


@pytest.mark.parametrize('omega_v', [0.0, 1.0, 2.5])
def test_reward_terms_on_hand_set_states(omega_v):
  w = curriculum.PAPER.phases[-1].weights  # ω_E 0.2, ω_l 0.2, C1 1, C2 1, C3 0.5
  env = suite.load('passive_biped', 'train', task_kwargs={'omega_v_range': (omega_v, omega_v),
                                                          'weights': w})
  env.reset()
  env.task.before_step(env.physics, np.zeros(2), env.random_state)
  scale = 1 / (1 + omega_v)
  # Forward at 1.2 m/s, legs opening at 0.3 rad/s (below C3), energy up 2 J.
  r = _set_velocities_and_reward(env, 1.2, 0.2, -0.1, 2.0)
  assert r == pytest.approx(scale * (-0.2 * 2.0 + omega_v * 1.2 + 0.0 + 1.0 + 0.2 * 0.3))
  # Backward: f_forward = −C1; leg rate capped at C3 = 0.5; energy down 3 J counts as |−3|.
  r = _set_velocities_and_reward(env, -0.4, 2.0, -1.0, -3.0)
  assert r == pytest.approx(scale * (-0.2 * 3.0 - omega_v * 0.4 - 1.0 + 1.0 + 0.2 * 0.5))
  terms = env.task.last_reward_terms
  assert terms == pytest.approx({'energy': -0.6, 'velocity': -0.4 * omega_v, 'forward': -1.0,
                                 'alive': 1.0, 'leg': 0.1, 'fall': 0.0})


def test_reward_without_normalisation_and_with_forward_threshold():
  w = curriculum.PAPER.phases[-1].weights
  env = suite.load('passive_biped', 'train', task_kwargs={
      'omega_v_range': (2.0, 2.0), 'weights': w, 'normalise': False, 'forward_threshold': 0.3})
  env.reset()
  env.task.before_step(env.physics, np.zeros(2), env.random_state)
  # 0.2 m/s is forward but below the threshold: f_forward = −C1; no 1/(1+ω_v).
  r = _set_velocities_and_reward(env, 0.2, 0.0, 0.0, 0.0)
  assert r == pytest.approx(2.0 * 0.2 - 1.0 + 1.0)


def test_energy_matches_mujoco_and_hand_computed_springs(env):
  physics = env.physics
  rng = np.random.RandomState(1)
  for _ in range(100):
    env.step(rng.uniform(-1, 1, 2))
    e = biped_suite.energies(physics)
    assert e.total == pytest.approx(physics.data.energy.sum(), rel=1e-9, abs=1e-9)
    assert e.kinetic == pytest.approx(physics.data.energy[1], rel=1e-9, abs=1e-9)
    assert e.total == pytest.approx(e.kinetic + e.potential + e.elastic)
  # Springs alone: displace k3 by 1 cm, wobbling mass by 2 cm, hip by 0.1 rad, at rest.
  with physics.reset_context():
    physics.named.data.qpos[PREFIX + 'root_z'] = 2.0
    physics.named.data.qpos[PREFIX + 'contraction_r'] = 0.01
    physics.named.data.qpos[PREFIX + 'wobble_r'] = 0.02
    physics.named.data.qpos[PREFIX + 'hip_l'] = 0.1
  expected = (0.5 * 10000 * 0.01**2 + 0.5 * 6000 * 0.02**2 + 0.5 * 6000 * (0.01 - 0.02)**2
              + 0.5 * 25 * 0.1**2)
  e = biped_suite.energies(physics)
  assert e.elastic == pytest.approx(expected)
  assert e.kinetic == 0.0
  # Lifting the whole rigid pose by 0.5 m adds m·g·Δz = 40 kg · 9.81 m/s² · 0.5 m.
  with physics.reset_context():
    physics.named.data.qpos[PREFIX + 'root_z'] = 2.5
    physics.named.data.qpos[PREFIX + 'contraction_r'] = 0.01
    physics.named.data.qpos[PREFIX + 'wobble_r'] = 0.02
    physics.named.data.qpos[PREFIX + 'hip_l'] = 0.1
  assert biped_suite.energies(physics).potential - e.potential == pytest.approx(40 * 9.81 * 0.5)


def test_the_episode_ends_with_discount_zero_when_the_hip_tilts_past_1_4_rad(env):
  physics = env.physics
  physics.named.data.qpos[PREFIX + 'root_pitch'] = 1.45
  time_step = env.step(np.zeros(2))
  assert time_step.step_type == dm_env.StepType.LAST
  assert time_step.discount == 0.0
  assert env.step(np.zeros(2)).first()  # the next step resets, as in dm_control


def test_a_fall_penalty_is_paid_on_the_falling_step_only():
  rewards = {}
  for penalty, normalise in ((0.0, True), (50.0, True), (50.0, False)):
    env = suite.load('passive_biped', 'command', task_kwargs=dict(
        random=0, omega_v=1.0, fall_penalty=penalty, normalise=normalise))
    env.reset()
    standing = env.step(np.zeros(2))
    assert env.task.last_reward_terms['fall'] == 0.0
    env.physics.named.data.qpos[PREFIX + 'root_pitch'] = 1.45
    fallen = env.step(np.zeros(2))
    assert fallen.discount == 0.0 and env.task.last_reward_terms['fall'] == -penalty
    rewards[penalty, normalise] = (standing.reward, fallen.reward)
  assert rewards[50.0, True][0] == rewards[0.0, True][0]
  assert rewards[50.0, True][1] == pytest.approx(rewards[0.0, True][1] - 50.0 / (1 + 1.0))
  assert rewards[50.0, False][1] == pytest.approx(2 * rewards[0.0, True][1] - 50.0)
  for bad in (-1.0, float('nan'), float('inf'), None, 'abc'):
    with pytest.raises(ValueError, match='fall_penalty must be a finite number >= 0'):
      suite.load('passive_biped', 'walk', task_kwargs={'fall_penalty': bad})


def test_the_time_limit_ends_with_discount_one():
  env = suite.load('passive_biped', 'walk', environment_kwargs={'time_limit': 0.05})
  env.reset()
  steps = [env.step(np.array([0.3, 0.3])) for _ in range(5)]
  assert [t.last() for t in steps] == [False] * 4 + [True]
  assert steps[-1].discount == 1.0
  assert env.physics.time() == pytest.approx(0.05)


def test_default_episode_is_exactly_1000_control_steps(env):
  env.reset()
  lasts = [env.step(np.full(2, 0.33)).last() for _ in range(1000)]
  assert lasts == [False] * 999 + [True]


def test_control_step_is_ten_physics_steps_of_1_ms(env):
  assert env.control_timestep() == pytest.approx(0.01)
  assert env.physics.timestep() == pytest.approx(0.001)
  start = env.physics.time()
  env.step(np.zeros(2))
  assert env.physics.time() - start == pytest.approx(0.01)  # ten 1 ms physics steps


def rollout(seed, task='train', steps=60, **task_kwargs):
  env = suite.load('passive_biped', task, task_kwargs={'random': seed, **task_kwargs})
  states = [biped_suite.flatten(env.reset().observation)]
  rng = np.random.RandomState(7)
  for _ in range(steps):
    states.append(biped_suite.flatten(env.step(rng.uniform(-1, 1, 2)).observation))
  return np.array(states)


def test_the_same_seed_gives_the_same_episode():
  np.testing.assert_array_equal(rollout(3), rollout(3))
  assert rollout(3)[0, 13] != rollout(4)[0, 13]  # ω_v is drawn from the seed


@pytest.mark.parametrize('task', sorted(suite.TASKS_BY_DOMAIN['passive_biped']))
def test_every_task_loads_and_steps(task):
  env = suite.load('passive_biped', task)
  time_step = env.reset()
  assert time_step.first()
  for _ in range(20):
    time_step = env.step(np.array([0.4, 0.4]))
  assert biped_suite.flatten(time_step.observation).shape == (14,)
  assert np.isfinite(time_step.reward)
  assert env.action_spec().shape == (2,)


def test_all_tasks_and_domains_are_listed():
  assert set(suite.ALL_TASKS) == {('passive_biped', name) for name in (
      'walk', 'run', 'command', 'transition', 'stepped_terrain', 'noise_injection', 'train')}


def test_number_checks_take_numpy_scalars_and_refuse_the_rest_by_name_and_unit():
  assert checks.nonnegative('omega_v', np.float32(1.5)) == 1.5
  assert checks.nonnegative('k_hip', np.int64(25), 'N·m/rad') == 25.0
  for bad in (-1.0, float('nan'), float('-inf'), None, '1.0', [1.0]):
    with pytest.raises(ValueError, match=r'^step_height must be a finite number >= 0 \[m\], got '):
      checks.nonnegative('step_height', bad, 'm')
  assert checks.interval('initial_speed_range', [np.float32(-0.5), 0.5], 'm/s') == (-0.5, 0.5)
  assert checks.probability('low_probability', 1) == 1.0
  for bad in ((0.5, 0.2), (-0.1, 0.2), (0, float('nan')), (0.1,), (0, 1, 2), 0.1, 'ab', None):
    with pytest.raises(ValueError, match=r'^step_height_range must be two finite numbers '
                                         r'0 <= low <= high \[m\], got '):
      checks.interval('step_height_range', bad, 'm', lowest=0)
  for bad in (-0.1, 1.5, float('nan'), None, '0.5'):
    with pytest.raises(ValueError, match=r'^low_probability must be in \[0, 1\], got '):
      checks.probability('low_probability', bad)


def test_commands_of_walk_run_and_transition():
  assert rollout(0, 'walk', 1)[:, biped_suite.OMEGA_V].tolist() == [0.0, 0.0]
  assert rollout(0, 'run', 1)[:, biped_suite.OMEGA_V].tolist() == [2.5, 2.5]
  assert rollout(0, 'command', 1, omega_v=1.3)[:, biped_suite.OMEGA_V].tolist() == [1.3, 1.3]
  with pytest.raises(ValueError, match='omega_v must be a finite number'):
    suite.load('passive_biped', 'command', task_kwargs={'omega_v': -1.0})
  env = suite.load('passive_biped', 'transition', task_kwargs={'ramp_start': 0.1},
                   environment_kwargs={'time_limit': 1.0})
  env.reset()
  commands = [biped_suite.flatten(env.step(np.zeros(2)).observation)[biped_suite.OMEGA_V]
              for _ in range(100)]
  assert commands[8] == 0.0                       # t = 0.09 s
  assert commands[39] == pytest.approx(1.25)      # t = 0.40 s, half-way up the 0.6 s ramp
  assert commands[-1] == pytest.approx(2.5)


def test_transition_knots_define_each_profile():
  assert suite.transition_knots('walk_to_run') == [(5.0, 0.0), (5.6, 2.5)]
  assert suite.transition_knots('run_to_walk', ramp_start=1.0) == [(1.0, 2.5), (1.6, 0.0)]
  assert suite.transition_knots('walk_run_walk') == [(5.0, 0.0), (5.6, 2.5), (15.0, 2.5),
                                                     (15.6, 0.0)]
  with pytest.raises(ValueError, match="'walk_to_run'"):
    suite.transition_knots('sprint_to_walk')
  with pytest.raises(ValueError, match="'walk_to_run'"):
    suite.load('passive_biped', 'transition', task_kwargs={'profile': 'sprint_to_walk'})


def test_unknown_names_and_kwargs_are_value_errors_that_list_the_valid_ones():
  with pytest.raises(ValueError, match='passive_biped'):
    suite.load('cheetah', 'walk')
  with pytest.raises(ValueError, match="'run'"):
    suite.load('passive_biped', 'sprint')
  with pytest.raises(ValueError, match='step_height'):
    suite.load('passive_biped', 'stepped_terrain', task_kwargs={'step_hieght': 0.01})
  with pytest.raises(ValueError, match='time_limit'):
    suite.load('passive_biped', 'walk', environment_kwargs={'n_steps': 3})
  with pytest.raises(ValueError, match='gait'):
    suite.load('passive_biped', 'noise_injection', task_kwargs={'gait': 'hop'})
  with pytest.raises(ValueError, match='observation'):
    suite.load('passive_biped', 'noise_injection', task_kwargs={'observation': 'z'})
  with pytest.raises(ValueError, match='step_height'):
    suite.load('passive_biped', 'stepped_terrain', task_kwargs={'step_height': -0.01})
  with pytest.raises(ValueError, match='profile'):
    suite.load('passive_biped', 'transition', task_kwargs={'profile': 'skip'})


@pytest.mark.parametrize('action', [[np.nan, 0.0], [0.0, np.inf]])
def test_non_finite_actions_raise_before_stepping_and_leave_the_env_usable(env, action):
  env.step(np.array([0.2, 0.2]))
  before = env.physics.get_state().copy()
  with pytest.raises(ValueError, match='finite'):
    env.step(np.array(action))
  np.testing.assert_array_equal(env.physics.get_state(), before)
  assert env.step(np.zeros(2)).mid()


@pytest.mark.parametrize('action', [np.zeros(3), np.zeros((1, 2)), np.zeros(0)])
def test_wrong_action_shapes_raise(env, action):
  with pytest.raises(ValueError, match='shape'):
    env.step(action)
  assert env.step(np.zeros(2)).mid()


def test_out_of_range_actions_are_clipped(env):
  env.step(np.array([3.0, -7.0]))
  np.testing.assert_array_equal(env.physics.data.ctrl, [1.0, -1.0])
  np.testing.assert_allclose(biped_suite.actuator_forces(env.physics), [600.0, -600.0])


def test_physics_divergence_ends_the_episode_with_a_warning(env, caplog):
  env.physics.named.data.qvel[PREFIX + 'root_x'] = np.nan
  with caplog.at_level(logging.WARNING):
    time_step = env.step(np.zeros(2))
  assert time_step.last() and time_step.discount == 0.0
  assert any('Physics state is invalid' in r.getMessage() for r in caplog.records)
  assert env.step(np.zeros(2)).first()


def test_noise_only_on_its_group_after_its_start_and_reproducible():
  def noisy(seed):
    env = suite.load('passive_biped', 'noise_injection', task_kwargs={
        'observation': 'phi', 'gait': 'walk', 'start': 0.05, 'random': seed})
    clean = suite.load('passive_biped', 'walk')
    out = []
    for e in (env, clean):
      e.reset()
      out.append(np.array([biped_suite.flatten(e.step(np.full(2, 0.3)).observation)
                           for _ in range(10)]))
    return out
  noisy_a, clean = noisy(0)
  noisy_b, _ = noisy(0)
  noisy_c, _ = noisy(1)
  np.testing.assert_array_equal(noisy_a, noisy_b)
  assert not np.array_equal(noisy_a, noisy_c)
  diff = noisy_a - clean
  phi = [7, 9]
  others = [i for i in range(14) if i not in phi]
  np.testing.assert_array_equal(diff[:, others], 0.0)
  np.testing.assert_array_equal(diff[:4, phi], 0.0)         # t <= 0.04 s: before the noise
  assert np.all(diff[5:, phi] != 0.0)
  assert 0.1 < np.std(diff[5:, phi]) < 1.0                  # σ_walk,φ = 0.4433 rad


def test_stepped_terrain_rises_by_step_height_every_half_metre():
  env = suite.load('passive_biped', 'stepped_terrain', task_kwargs={'step_height': 0.01})
  model = env.physics.model
  steps = [i for i in range(model.ngeom) if (model.id2name(i, 'geom') or '').startswith('step')]
  assert len(steps) >= 60  # 30 m of track and more
  pos, size = model.geom_pos[steps], model.geom_size[steps]
  np.testing.assert_allclose(np.diff(pos[:, 0]), 0.5)
  np.testing.assert_allclose(pos[:, 2] + size[:, 2], 0.01 * np.arange(1, len(steps) + 1))
  assert pos[0, 0] - size[0, 0] == pytest.approx(0.5)


def test_foot_contacts_and_thigh_com():
  env = suite.load('passive_biped', 'walk')
  env.reset()
  for _ in range(20):
    env.step(np.full(2, 0.33))
  assert biped_suite.foot_contacts(env.physics) == (True, True)
  com = biped_suite.thigh_com_relative_to_hip(env.physics)
  assert com.shape == (2, 2)
  assert np.all(com[:, 1] < -0.1)        # thighs hang below the hip
  assert com[0, 0] > 0 > com[1, 0]       # right leg forward at reset (φ_r = +0.2)
  with env.physics.reset_context():
    env.physics.named.data.qpos[PREFIX + 'root_z'] = 2.0
  assert biped_suite.foot_contacts(env.physics) == (False, False)
  np.testing.assert_allclose(biped_suite.h_dot(env.physics), 0.0)


def test_train_task_switches_phase_between_episodes():
  env = suite.load('passive_biped', 'train', task_kwargs={'random': 0})
  lp3 = curriculum.PAPER.phases[-1]
  env.task.set_phase(lp3)
  draws = [biped_suite.flatten(env.reset().observation)[13] for _ in range(30)]
  assert env.task.weights == lp3.weights
  assert max(draws) > 1.0 and min(draws) >= 0.0 and max(draws) <= 2.5
  with pytest.raises(ValueError, match='RewardWeights'):
    env.task.weights = {'omega_E': 0.2}
  assert isinstance(env.task, tasks.Train)


def test_training_on_random_steps_draws_a_height_per_episode_from_the_seed():
  def heights(seed, episodes=4):
    env = suite.load('passive_biped', 'train',
                     task_kwargs={'random': seed, 'step_height_range': (0.002, 0.01)})
    found = []
    for _ in range(episodes):
      env.reset()
      arena = env.task.arena
      tops = env.physics.bind(arena.steps).pos[:, 2] + env.physics.bind(arena.steps).size[:, 2]
      np.testing.assert_allclose(tops, arena.step_height * np.arange(1, len(tops) + 1))
      found.append(arena.step_height)
    return found
  first = heights(1)
  assert first == heights(1) and first != heights(2)
  assert all(0.002 <= h <= 0.01 for h in first) and len(set(first)) == 4
  env = suite.load('passive_biped', 'train', task_kwargs={'step_height_range': (0.0, 0.01)})
  env.reset()
  last = env.physics.bind(env.task.arena.steps[-1])
  assert last.pos[0] + last.size[0] >= 10 * 5.0  # a 10 s episode at 5 m/s stays on steps
  with pytest.raises(ValueError, match='step_height_range'):
    suite.load('passive_biped', 'train', task_kwargs={'step_height_range': (0.01, 0.0)})
  env = suite.load('passive_biped', 'stepped_terrain', task_kwargs={'step_height': 0.004})
  with pytest.raises(ValueError, match=r'step_height must be in \[0, 0.004\]'):
    env.task.arena.set_step_height(env.physics, 0.005)


def reset_speeds(env, episodes=5):
  """The forward hip speed [m/s] at the start of each of `episodes` resets of `env`."""
  found = []
  for _ in range(episodes):
    env.reset()
    found.append(float(signals.x_dot(env.physics)))
  return found


def test_training_from_a_moving_start_draws_a_speed_per_episode_from_the_seed():
  def start_speeds(seed, **kwargs):
    return reset_speeds(suite.load('passive_biped', 'train',
                                   task_kwargs=dict(random=seed, **kwargs)))
  first = start_speeds(1, initial_speed_range=(0.1, 0.5))
  assert first == start_speeds(1, initial_speed_range=(0.1, 0.5)) and first != start_speeds(
      2, initial_speed_range=(0.1, 0.5))
  assert all(0.1 <= v <= 0.5 for v in first) and len(set(first)) == 5
  # Without a range every episode starts at initial_speed, and the task's stream gives the
  # command draws alone, as in the paper; a range takes a draw of its own each episode.
  assert start_speeds(1, initial_speed=0.3) == [0.3] * 5
  def omega_v_draws(**kwargs):
    env = suite.load('passive_biped', 'train', task_kwargs=dict(random=1, **kwargs))
    return [float(biped_suite.flatten(env.reset().observation)[13]) for _ in range(3)]
  stream, command = np.random.RandomState(1), commands.Uniform(
      *curriculum.PAPER.phases[0].omega_v_range)
  alone = []
  for _ in range(3):
    command.initialize_episode(stream)
    alone.append(command.value)
  assert omega_v_draws(initial_speed=0.3) == alone
  assert omega_v_draws(initial_speed_range=(0.3, 0.3)) != alone
  for bad, message in [((0.5, 0.1), 'low <= high'), ((0.0, float('inf')), 'finite')]:
    with pytest.raises(ValueError, match=message):
      suite.load('passive_biped', 'train', task_kwargs={'initial_speed_range': bad})
  with pytest.raises(ValueError, match='not both'):
    suite.load('passive_biped', 'train',
               task_kwargs={'initial_speed_range': (0.0, 0.5), 'initial_speed': 0.3})


@pytest.mark.parametrize('own_start', [dict(initial_speed=0.3),
                                       dict(initial_speed_range=(0.1, 0.2))])
def test_a_phase_start_speed_range_replaces_the_task_start_until_a_phase_without_one(own_start):
  env = suite.load('passive_biped', 'train', task_kwargs=dict(random=0, **own_start))
  low, high = own_start.get('initial_speed_range', (0.3, 0.3))
  lp2, lp3 = curriculum.PAPER.with_initial_speeds((1.0, 2.5), ('LP3',)).phases[1:]
  env.task.set_phase(lp3)
  fast = reset_speeds(env)
  assert all(1.0 <= v <= 2.5 for v in fast) and len(set(fast)) == 5
  env.task.set_phase(lp2)
  assert all(low - 1e-9 <= v <= high + 1e-9 for v in reset_speeds(env))


def test_signals_read_the_named_joints_right_leg_first(env):
  physics = env.physics
  env.step(np.array([0.5, -0.3]))
  qpos, qvel = physics.named.data.qpos, physics.named.data.qvel

  def legs(values, joint):
    return np.concatenate([values[PREFIX + f'{joint}_{leg}'] for leg in 'rl'])
  assert signals.hip_x(physics) == qpos[PREFIX + 'root_x']
  assert signals.x_dot(physics) == qvel[PREFIX + 'root_x']
  assert signals.theta(physics) == qpos[PREFIX + 'root_pitch']
  np.testing.assert_array_equal(signals.phi(physics), legs(qpos, 'hip'))
  np.testing.assert_array_equal(signals.phi_dot(physics), legs(qvel, 'hip'))
  np.testing.assert_array_equal(signals.h(physics), legs(qpos, 'thigh_slide'))
  np.testing.assert_array_equal(signals.h_dot(physics), legs(qvel, 'thigh_slide'))
  np.testing.assert_array_equal(signals.actuator_forces(physics),
                                legs(physics.named.data.qfrc_actuator, 'thigh_slide'))


def test_the_recorder_stacks_each_named_signal(env):
  with pytest.raises(ValueError, match='nothing recorded'):
    trace.Recorder().trace()
  recorder = trace.Recorder()
  for omega_v in (0.0, 0.5, 1.0):
    env.step(np.array([0.5, -0.3]))
    recorder.record(env.physics, omega_v)
  recorded = recorder.trace()
  assert len(recorded) == 3 and recorded.omega_v.tolist() == [0.0, 0.5, 1.0]
  assert recorded.contacts.dtype == bool and recorded.contacts.shape == (3, 2)
  assert recorded.phi.shape == recorded.force.shape == (3, 2)
  assert recorded.thigh_com.shape == (3, 2, 2)
  assert recorded.time[-1] == env.physics.time()
  np.testing.assert_array_equal(recorded.phi[-1], signals.phi(env.physics))
  last = biped_suite.energies(env.physics)
  for name in biped_suite.Energies._fields:
    assert recorded.energy(name)[-1] == getattr(last, name)
