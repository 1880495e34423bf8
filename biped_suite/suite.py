"""`load(domain_name, task_name, ...)`, as `dm_control.suite.load`, for the passive biped."""

import inspect

from dm_control import composer

from biped_suite import arenas, commands, noise, tasks, walker

DOMAIN = 'passive_biped'
EPISODE_SECONDS = 10.0      # 1000 control steps of 10 ms, the paper's episode.
WALK_COMMAND = 0.0          # ω_v of steady walking (§3.1).
RUN_COMMAND = 2.5           # ω_v of steady running (§3.1).
RAMP_START = 5.0            # [s] of steady gait before a transition ramp starts.
RAMP_DURATION = commands.RAMP_DURATION  # [s] of a transition ramp (§3.5).
RETURN_DELAY = 10.0         # [s] between the two ramps of walk -> run -> walk.
NOISE_START = 3.0           # [s] of clean observations before noise starts.
TRANSITION_PROFILES = ('walk_to_run', 'run_to_walk', 'walk_run_walk')
ENVIRONMENT_KWARGS = ('time_limit',)
# task_kwargs that build the walker, `walker.PassiveBiped` (the hip springs of Table 1).
WALKER_KWARGS = tuple(name for name in inspect.signature(walker.PassiveBiped._build).parameters
                      if name not in ('self', 'name'))
# task_kwargs that every task takes: the walker's, the reward's reading and the initial state.
COMMON_TASK_KWARGS = tuple(
    name for name in inspect.signature(tasks.Locomotion).parameters
    if name not in ('command', 'walker', 'arena', 'weights', 'observation_noise')) + WALKER_KWARGS


def command(omega_v=WALK_COMMAND, **kwargs):
  """A constant command `omega_v` on flat ground."""
  return tasks.Locomotion(commands.Constant(omega_v), **kwargs)


def walk(**kwargs):
  """Steady walking command, ω_v = 0."""
  return command(WALK_COMMAND, **kwargs)


def run(**kwargs):
  """Steady running command, ω_v = 2.5."""
  return command(RUN_COMMAND, **kwargs)


def transition_knots(profile, ramp_start=RAMP_START, ramp_duration=RAMP_DURATION):
  """The (time [s], ω_v) knots of a transition `profile` (§3.5): ω_v ramps 0 -> 2.5, 2.5 -> 0,
  or 0 -> 2.5 -> 0 in `ramp_duration` [s] from `ramp_start` [s]; two knots per ramp."""
  if profile not in TRANSITION_PROFILES:
    raise ValueError(f'profile must be one of {TRANSITION_PROFILES}, got {profile!r}')
  up, down = RUN_COMMAND, WALK_COMMAND
  ramp_end = ramp_start + ramp_duration
  return {
      'walk_to_run': [(ramp_start, down), (ramp_end, up)],
      'run_to_walk': [(ramp_start, up), (ramp_end, down)],
      'walk_run_walk': [(ramp_start, down), (ramp_end, up), (ramp_start + RETURN_DELAY, up),
                        (ramp_end + RETURN_DELAY, down)],
  }[profile]


def transition(profile='walk_to_run', knots=None, ramp_start=RAMP_START,
               ramp_duration=RAMP_DURATION, **kwargs):
  """The ω_v ramps of a transition `profile` (`transition_knots`), or any (time [s], ω_v)
  `knots`."""
  if knots is None:
    knots = transition_knots(profile, ramp_start, ramp_duration)
  return tasks.Locomotion(commands.Schedule(knots), **kwargs)


def stepped_terrain(step_height=0.005, command=WALK_COMMAND, **kwargs):
  """Constant ω_v = `command` on an ascending staircase of `step_height` [m] every 0.5 m."""
  return tasks.Locomotion(commands.Constant(command),
                          arena=arenas.SteppedTerrain(step_height=step_height), **kwargs)


def noise_injection(observation='x_dot', gait='walk', start=NOISE_START, **kwargs):
  """Steady `gait` with Table 3's Gaussian noise on one observation group from `start` [s]."""
  if gait not in noise.SIGMA:
    raise ValueError(f'gait must be one of {sorted(noise.SIGMA)}, got {gait!r}')
  if observation not in noise.GROUPS:
    raise ValueError(f'observation must be one of {sorted(noise.GROUPS)}, got {observation!r}')
  command = WALK_COMMAND if gait == 'walk' else RUN_COMMAND
  return tasks.Locomotion(commands.Constant(command),
                          observation_noise=(observation, noise.SIGMA[gait][observation], start),
                          **kwargs)


def train(**kwargs):
  """ω_v uniform per episode; `task.set_phase(phase)` switches curriculum phase."""
  return tasks.Train(**kwargs)


TASKS_BY_DOMAIN = {DOMAIN: {
    'walk': walk, 'run': run, 'command': command, 'transition': transition, 'stepped_terrain': stepped_terrain,
    'noise_injection': noise_injection, 'train': train,
}}
ALL_TASKS = tuple((DOMAIN, name) for name in TASKS_BY_DOMAIN[DOMAIN])


def _task_parameters(builder):
  own = [name for name, p in inspect.signature(builder).parameters.items()
         if p.kind is not p.VAR_KEYWORD]
  shared = [name for name in inspect.signature(tasks.Locomotion).parameters
            if name not in ('command', 'walker', 'arena', 'observation_noise')]
  shared += WALKER_KWARGS
  if builder is train:
    own += [name for name in inspect.signature(tasks.Train).parameters if name != 'kwargs']
    shared.remove('weights')
  return sorted(set(own + shared))


def load(domain_name, task_name, task_kwargs=None, environment_kwargs=None):
  """A `composer.Environment` for `task_name` of the passive biped.

  Args:
    domain_name: 'passive_biped'.
    task_name: one of `TASKS_BY_DOMAIN['passive_biped']`.
    task_kwargs: the task builder's keyword arguments, the walker's (`WALKER_KWARGS`: the hip
      springs), and `random` (a seed or `np.random.RandomState`) as in `dm_control.suite`.
    environment_kwargs: `time_limit` [s] (default 10 s, 1000 control steps).
  """
  if domain_name not in TASKS_BY_DOMAIN:
    raise ValueError(f'unknown domain {domain_name!r}; valid: {sorted(TASKS_BY_DOMAIN)}')
  builders = TASKS_BY_DOMAIN[domain_name]
  if task_name not in builders:
    raise ValueError(f'unknown task {task_name!r} of {domain_name}; valid: {sorted(builders)}')
  task_kwargs = dict(task_kwargs or {})
  random_state = task_kwargs.pop('random', None)
  valid = _task_parameters(builders[task_name])
  unknown = sorted(set(task_kwargs) - set(valid))
  if unknown:
    raise ValueError(f'unknown task_kwargs {unknown} for {task_name}; valid: {valid + ["random"]}')
  environment_kwargs = dict(environment_kwargs or {})
  unknown = sorted(set(environment_kwargs) - set(ENVIRONMENT_KWARGS))
  if unknown:
    raise ValueError(f'unknown environment_kwargs {unknown}; valid: {list(ENVIRONMENT_KWARGS)}')
  time_limit = environment_kwargs.get('time_limit', EPISODE_SECONDS)
  if not time_limit > 0:
    raise ValueError(f'time_limit must be > 0 [s], got {time_limit!r}')
  biped = walker.PassiveBiped(**{name: task_kwargs.pop(name) for name in WALKER_KWARGS
                                 if name in task_kwargs})
  task = builders[task_name](walker=biped, **task_kwargs)
  # composer compares the accumulated physics time with the limit; half a physics step of slack
  # makes a 10 s limit end after exactly 1000 control steps despite rounding.
  return composer.Environment(
      task, time_limit=time_limit - 0.5 * tasks.PHYSICS_TIMESTEP, random_state=random_state,
      recompile_mjcf_every_episode=False, strip_singleton_obs_buffer_dim=True,
      raise_exception_on_physics_error=False)
