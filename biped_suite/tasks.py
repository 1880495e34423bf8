"""The locomotion task of §2.3: a speed command ω_v, the reward of Eq. 2, termination on a fall."""

import collections
import math

import numpy as np
from dm_control import composer
from dm_control.composer.observation import observable

from biped_suite import arenas, checks, commands, curriculum, noise, rewards, signals
from biped_suite.observation import ACTION_SIZE, STATE_NAMES
from biped_suite.walker import PassiveBiped

PHYSICS_TIMESTEP = 0.001   # [s]; c2 = 650 N·s/m on the 1 kg foot needs ~1 ms (BUILD_NOTES.md).
CONTROL_TIMESTEP = 0.01    # [s]; 1000 control steps make the paper's 10 s episode.
# composer runs its Python hooks and observation bookkeeping after every physics step, which
# would cost more than the physics itself. So composer is told of COMPOSER_SUBSTEPS steps of
# HOOK_TIMESTEP per control step, each of which it advances by one 1 ms step; after composer's
# first substep, `after_substep` advances the other STEPS_PER_CONTROL - COMPOSER_SUBSTEPS ms
# in one `physics.step(nstep)` call. `env.physics.timestep()` is the true 1 ms. Two composer
# substeps, not one, keep composer's fast path for observables with a buffer of 1.
COMPOSER_SUBSTEPS = 2
HOOK_TIMESTEP = CONTROL_TIMESTEP / COMPOSER_SUBSTEPS
STEPS_PER_CONTROL = round(CONTROL_TIMESTEP / PHYSICS_TIMESTEP)
FALL_ANGLE = 1.4           # |θ| beyond this [rad] ends the episode with discount 0 (§2.3.1).
INITIAL_LEG_SPLIT = 0.2    # φ_r = −φ_l at reset [rad].
INITIAL_SPEED = 0.0        # ẋ at reset [m/s].
FINAL_WEIGHTS = curriculum.PAPER.phases[-1].weights  # reward weights of evaluation tasks (LP3).
# [m] of steps under a training episode: 10 s at 5 m/s, beyond the agent's running speeds.
TRAINING_TERRAIN_LENGTH = 60.0


class Locomotion(composer.Task):
  """The biped follows a speed command ω_v; reward Eq. 2–6; ends when |θ| > 1.4 rad."""

  def __init__(self, command, walker=None, arena=None, weights=FINAL_WEIGHTS, normalise=True,
               forward_threshold=0.0, fall_penalty=0.0,
               initial_leg_split=INITIAL_LEG_SPLIT, initial_speed=INITIAL_SPEED,
               observation_noise=None):
    """Builds the task.

    Args:
      command: a `biped_suite.commands` object giving ω_v at a simulation time.
      walker: a `walker.PassiveBiped`; Table 1's by default.
      arena: a `composer.Arena`; `arenas.Flat()` by default.
      weights: `rewards.RewardWeights` (a Table 2 row); can be changed between episodes.
      normalise: apply 1/(1+ω_v) to the reward (False is the ablation of Fig. 13B).
      forward_threshold: f_forward = −C1 when ẋ is below this [m/s]; the paper's is 0.
      fall_penalty: f_fall = −fall_penalty [reward units] on the step that falls, inside
        Eq. 2's bracket; the paper has none (0). A physics divergence, which composer ends
        with reward 0, does not pay it.
      initial_leg_split: φ_r = −φ_l at reset [rad].
      initial_speed: forward hip speed at reset [m/s].
      observation_noise: None, or (group, sigma, start): Gaussian noise of std `sigma` on the
        `noise.GROUPS[group]` observables from simulation time `start` [s] on.
    """
    self._command = command
    self.weights = weights
    self.normalise = bool(normalise)
    self.forward_threshold = float(forward_threshold)
    self.fall_penalty = checks.nonnegative('fall_penalty', fall_penalty, 'reward units')
    if not 0 <= initial_leg_split < 0.7:
      raise ValueError(f'initial_leg_split must be in [0, 0.7) rad, got {initial_leg_split!r}')
    if not math.isfinite(initial_speed):
      raise ValueError(f'initial_speed must be finite [m/s], got {initial_speed!r}')
    self._initial_leg_split = float(initial_leg_split)
    self._initial_speed = float(initial_speed)
    self._arena = arena if arena is not None else arenas.Flat()
    self._arena.mjcf_model.option.integrator = 'implicitfast'
    self._arena.mjcf_model.option.flag.energy = 'enable'  # MuJoCo sums E_t in C every step.
    self._walker = walker if walker is not None else PassiveBiped()
    self._arena.attach(self._walker)
    self.set_timesteps(control_timestep=CONTROL_TIMESTEP, physics_timestep=HOOK_TIMESTEP)
    self._time = 0.0
    self._observables = self._build_observables(observation_noise)

    self.omega_v = 0.0  # the command the current step's action was chosen under.
    self._advance_pending = False  # whether this control step's bulk physics steps are due
    self.last_energy_change = 0.0
    self.last_reward_terms = {}
    self._energy = None
    self._fallen = False

  def _build_observables(self, observation_noise):
    """s_t in the order of §2.3.1: the walker's proprioception (13 states), then the command
    ω_v; all enabled, with `observation_noise` (None, or (group, sigma, start)) on its group's
    states."""
    proprioception = self._walker.observables.proprioception
    for item in proprioception:
      item.enabled = True
    if observation_noise is not None:
      group, sigma, start = observation_noise
      if group not in noise.GROUPS:
        raise ValueError(f'unknown observation group {group!r}; valid: {sorted(noise.GROUPS)}')
      corruptor = noise.GaussianNoise(sigma, start, clock=lambda: self._time)
      for name in noise.GROUPS[group]:
        getattr(self._walker.observables, name).corruptor = corruptor
    omega_v = observable.Generic(lambda physics: np.array([self._command(physics.time())]))
    omega_v.enabled = True
    prefix = self._walker.mjcf_model.model + '/'
    observables = collections.OrderedDict(
        (prefix + name, item) for name, item in zip(STATE_NAMES[:-1], proprioception))
    observables['omega_v'] = omega_v
    return observables

  @property
  def root_entity(self):
    return self._arena

  @property
  def walker(self):
    return self._walker

  @property
  def arena(self):
    return self._arena

  @property
  def command(self):
    return self._command

  @property
  def weights(self):
    return self._weights

  @weights.setter
  def weights(self, value):
    if not isinstance(value, rewards.RewardWeights):
      raise ValueError(f'weights must be a RewardWeights, got {type(value).__name__}')
    self._weights = value

  @property
  def observables(self):
    """The observables in s_t order (overridden so that flattening the dict in order is s_t)."""
    return self._observables

  def initialize_episode(self, physics, random_state):
    self._command.initialize_episode(random_state)
    self._walker.set_pose(physics, self._initial_leg_split, self._initial_speed)
    physics.forward()
    self._energy = float(physics.data.energy.sum())
    self._time = physics.time()
    self.omega_v = self._command(self._time)
    self.last_energy_change = 0.0
    self._fallen = False

  def before_step(self, physics, action, random_state):
    action = np.asarray(action, dtype=np.float64)
    if action.shape != (ACTION_SIZE,):
      raise ValueError(f'action must have shape ({ACTION_SIZE},), got {action.shape}')
    if not np.isfinite(action).all():
      raise ValueError(f'action must be finite, got {action}')
    self.omega_v = self._command(physics.time())
    self._walker.apply_action(physics, action.clip(-1.0, 1.0), random_state)
    self._advance_pending = True

  def after_substep(self, physics, random_state):
    del random_state
    if self._advance_pending:
      self._advance_pending = False
      physics.step(nstep=STEPS_PER_CONTROL - COMPOSER_SUBSTEPS)

  def after_step(self, physics, random_state):
    del random_state
    total = float(physics.data.energy.sum())  # = signals.energies(physics).total, tested.
    self.last_energy_change = total - self._energy
    self._energy = total
    self._time = physics.time()
    self._fallen = abs(signals.theta(physics)) > FALL_ANGLE

  def after_compile(self, physics, random_state):
    del random_state
    physics.model.opt.timestep = PHYSICS_TIMESTEP

  def get_reward(self, physics):
    phi_r_dot, phi_l_dot = signals.phi_dot(physics)
    self.last_reward_terms = rewards.reward_terms(
        self._weights, self.omega_v, signals.x_dot(physics), self.last_energy_change,
        phi_r_dot, phi_l_dot, self.forward_threshold, self._fallen, self.fall_penalty)
    return rewards.support_scale(self.omega_v, self.normalise) * sum(
        self.last_reward_terms.values())

  def should_terminate_episode(self, physics):
    del physics
    return self._fallen

  def get_discount(self, physics):
    del physics
    return 0.0 if self._fallen else 1.0


def initial_speeds(initial_speed, initial_speed_range):
  """The checked (low, high) [m/s] that `Train` draws each episode's start speed from, or None
  for every episode at `initial_speed`. A range with a non-default `initial_speed`, which it
  would silently replace, raises ValueError."""
  if initial_speed_range is None:
    return None
  speeds = checks.interval('initial_speed_range', initial_speed_range, 'm/s')
  if initial_speed != INITIAL_SPEED:
    raise ValueError('pass initial_speed or initial_speed_range, not both')
  return speeds


class Train(Locomotion):
  """§2.3.2: ω_v drawn uniformly per episode; reward weights and range settable between episodes."""

  def __init__(self, omega_v_range=curriculum.PAPER.phases[0].omega_v_range,
               weights=curriculum.PAPER.phases[0].weights, low_command_probability=0.0,
               command_switch_probability=0.0, step_height_range=None,
               initial_speed_range=None, **kwargs):
    """`low_command_probability`: share of episodes at the range's lowest ω_v instead of a
    uniform draw. `command_switch_probability`: share of episodes whose ω_v changes once, to a
    second draw (`commands.Uniform`). Both are 0, the paper's, by default.
    `step_height_range`: None (flat ground, the paper's), or (low, high) [m]: every episode on
    the stepped terrain of §3.4 with a step height drawn uniformly from it.
    `initial_speed_range`: None (every episode starts at `initial_speed`, the paper's), or
    (low, high) [m/s]: each episode's start speed drawn uniformly from it, in place of
    `initial_speed`."""
    self._initial_speeds = initial_speeds(kwargs.get('initial_speed', INITIAL_SPEED),
                                          initial_speed_range)
    arena = None
    if step_height_range is not None:
      self._step_heights = low, high = checks.interval('step_height_range', step_height_range,
                                                       'm', lowest=0)
      arena = arenas.SteppedTerrain(step_height=high, max_step_height=high,
                                    length=TRAINING_TERRAIN_LENGTH)
    super().__init__(command=commands.Uniform(*omega_v_range, low_command_probability,
                                              command_switch_probability),
                     weights=weights, arena=arena, **kwargs)
    self._own_start = (self._initial_speed, self._initial_speeds)  # a phase's range replaces

  def initialize_episode(self, physics, random_state):
    if isinstance(self.arena, arenas.SteppedTerrain):
      self.arena.set_step_height(physics, random_state.uniform(*self._step_heights))
    if self._initial_speeds is not None:
      self._initial_speed = random_state.uniform(*self._initial_speeds)
    super().initialize_episode(physics, random_state)

  def set_phase(self, phase):
    """Switches to a `curriculum.Phase`: its reward weights at once, its ω_v range and shares
    of low-command and switch episodes from the next episode's draw (they replace the
    constructor's), and its start speed range if it has one (else the constructor's start).
    Call it between episodes."""
    self.command.set_range(*phase.omega_v_range)
    self.command.set_low_probability(phase.low_command_probability)
    self.command.set_switch_probability(phase.command_switch_probability)
    self.weights = phase.weights
    if phase.initial_speed_range is None:
      self._initial_speed, self._initial_speeds = self._own_start
    else:
      self._initial_speeds = tuple(phase.initial_speed_range)
