"""The options of a training run, each named once, in `RunOptions`.

The trainer's flags, the checkpoint's config (`recorded`), the policy sidecar and the task
options of every environment of a run (`TASK_OPTIONS`) derive from it. Its defaults are the
project's recipe, what a bare `python -m agents.train` runs; `PAPER` is the overlay that reads
§2.3 and Table 2 literally (`--recipe=paper`), and `LP3_AT_600K` the shipped policy's recipe
(`--recipe=lp3_at_600k`).
"""

import dataclasses
from typing import Optional

from agents.learner.sac import Config
from biped_suite import checks, suite, tasks
from biped_suite.commands import RAMP_DURATION, SWITCH_WINDOW

# What a field is for (its `group` metadata):
RESULT = 'result'  # defines the run: recorded, and a resumed run must have the same value
SPEED = 'speed'    # how the run is computed, not what: recorded, may change on resume
RUN = 'run'        # where and how often it writes: not recorded


def option(default, help, *, group=RESULT, choices=None):  # pylint: disable=redefined-builtin
  """A `RunOptions` field: its default, a one-line `help` with units, and metadata."""
  return dataclasses.field(default=default, metadata=dict(help=help, group=group,
                                                          choices=choices))


@dataclasses.dataclass(frozen=True)
class RunOptions:
  """Everything `agents.train` needs; the defaults are the project's recipe."""

  workdir: Optional[str] = option(None, 'Folder for logs, checkpoints and the policy file.',
                                  group=RUN)
  resume: bool = option(False, 'Continue from --workdir/checkpoint.pt if it exists.', group=RUN)
  total_steps: int = option(3_000_000, 'Environment steps in all.')
  seed: int = option(0, 'Seed of the environment, the networks and the replay draws.')
  curriculum: str = option(
      'scaled', 'paper: Table 2 at its step counts (LP1 to 0.5M, LP2 to 3M, then LP3); '
      'scaled: the same phase shares stretched to --total_steps.', choices=('paper', 'scaled'))
  phase_ends: tuple = option(
      (30_000, 120_000), 'lp1_end,lp2_end [steps]: LP1 ends and LP2 ends (LP3 starts) at '
      "these steps, and LP3 runs to --total_steps, in place of --curriculum's schedule; not "
      'given, they keep their shares of another --total_steps.')
  symmetry: str = option(
      'loss', 'f_sym (Eq. 7) added to the reward as the paper does, as an actor mirror loss '
      '(Yu et al. 2018), or not at all.', choices=('reward', 'loss', 'off'))
  learning_starts: int = option(5_000, 'Uniform random actions before learning starts.')
  replay_size: int = option(1_000_000, 'Replay capacity: the most recent transitions.')
  batch_size: int = option(Config.batch_size, 'Mini-batch size.')
  hidden: int = option(Config.hidden, 'Units in each of the two hidden layers.')
  gamma: float = option(Config.gamma, 'Discount γ.')
  alpha: float = option(Config.alpha, 'Entropy temperature α (initial value with --autotune).')
  autotune: bool = option(Config.autotune, 'Tune α towards entropy −2.')
  tau: float = option(Config.tau, 'Polyak rate of the target critics.')
  updates_per_step: int = option(
      1, 'SAC updates per environment step, each on a new batch (1: the paper).')
  n_step: int = option(
      1, 'Transitions of one episode whose discounted rewards each TD target sums before it '
      'bootstraps (1: one-step SAC, the paper).')
  lr: float = option(1e-3, 'Adam learning rate of actor and critics.')
  critic_layer_norm: bool = option(
      Config.critic_layer_norm, "Normalise each hidden layer of the critics over its units "
      'before the ReLU (layer normalisation without gain or bias).')
  crossq: bool = option(
      False, "CrossQ's critics (Bhatt et al. 2024): batch renormalisation before each layer, no "
      'target critics, the next pairs in one batch with the current ones; the update runs in '
      'one process (no actor worker).')
  actor_average_rate: float = option(
      1e-4, "Polyak rate of an average of the actor's weights that the "
      'evaluations, the gate and the policy files use in place of the actor; learning and '
      'acting are unchanged (0: the actor itself).')
  normalise: bool = option(True, 'Scale the reward by 1/(1+ω_v) (False: Fig. 13B).')
  fixed_omega_v_range: tuple = option((), 'low,high: ω_v range of LP1 and LP2 (Fig. 13C, D).')
  omega_v_range: tuple = option((), 'low,high: ω_v range of every phase (default: Table 2).')
  lp3_omega_v_range: tuple = option(
      (0.0, 2.93), 'low,high: ω_v range of LP3 alone (empty: Table 2, 0–2.5; the gate sweeps '
      '0–2.93).')
  low_command_probability: float = option(
      0.5, 'Share of episodes at the lowest ω_v of the phase instead of a uniform draw.')
  lp3_low_command_probability: Optional[float] = option(
      None, "Share of LP3's episodes at its lowest ω_v (default: --low_command_probability).")
  command_switch_probability: float = option(
      0.5, f'Share of episodes whose ω_v changes once: at a time drawn from {SWITCH_WINDOW[0]:g}–'
      f'{SWITCH_WINDOW[1]:g} s it ramps over {RAMP_DURATION:g} s to a second draw (0: one '
      'command per episode).')
  command_switch_from: str = option(
      'LP3', 'The first learning phase with --command_switch_probability; earlier phases keep '
      'one command per episode.', choices=('LP1', 'LP2', 'LP3'))
  init_from: Optional[str] = option(
      None, 'A checkpoint.pt whose networks and optimiser state start this run at step 0; the '
      'replay.pt beside it, if any, is its replay, else the policy (not random actions) fills '
      'one for --learning_starts steps.')
  without_lp1: bool = option(False, 'Drop LP1 (Fig. 13F).')
  without_lp2: bool = option(False, 'Drop LP2 (Fig. 13E).')
  forward_threshold: float = option(0.3, 'f_forward = −C1 when ẋ is below this [m/s].')
  fall_penalty: float = option(
      50.0, 'f_fall = −this [reward units] on the step that falls, inside the bracket of Eq. 2 '
      '(0: a fall costs only the reward it forgoes).')
  initial_speed: float = option(tasks.INITIAL_SPEED, 'Forward hip speed at reset [m/s].')
  initial_speed_range: tuple = option(
      (0.0, 0.5), 'low,high [m/s]: start each training episode at a forward hip speed drawn '
      'from [low, high] in place of --initial_speed (empty: every episode at --initial_speed; '
      'a given --initial_speed empties it); evaluations start at --initial_speed.')
  lp3_initial_speed_range: tuple = option(
      (), "low,high [m/s]: the start speed range of LP3's training episodes alone (default: "
      'the start of the other phases).')
  initial_leg_split: float = option(tasks.INITIAL_LEG_SPLIT, 'φ_r = −φ_l at reset [rad].')
  hip_spring: str = option('leg_to_hip', 'Hip spring layout.',
                           choices=('leg_to_hip', 'leg_to_leg'))
  step_height_range: tuple = option(
      (0.0, 0.015), 'low,high [m]: train every episode on the stepped terrain of §3.4 with a '
      'step height drawn from [low, high] (empty: flat ground).')
  k_hip: Optional[float] = option(None, 'Hip spring stiffness [N·m/rad] (default: Table 1, 25).')
  c_hip: Optional[float] = option(None, 'Hip damping [N·m·s/rad] (default: Table 1, 2).')
  collector: str = option(
      'inline', 'Step the environment in this process (inline) or in a second one, beside the '
      "learner's update (process). The same transitions either way.", group=SPEED,
      choices=('process', 'inline'))
  actor_gradients: str = option(
      'process', "Compute the actor's half of each update in a second process while this one "
      "computes the critics' (process), or both here (inline). The same numbers either way. "
      'On 2 cores, not with --collector=process too.', group=SPEED,
      choices=('process', 'inline'))
  checkpoint_every: int = option(50_000, 'Steps between checkpoints (at episode ends).',
                                 group=RUN)
  eval_every: int = option(50_000, 'Steps between evaluations (at episode ends).', group=RUN)
  gate: bool = option(
      True, 'At each evaluation until one passes, run the gate (agents.experiments.gate) on the '
      'current actor, stopping at its first failing stage; keep the first actor that passes as '
      'best.safetensors.', group=RUN)
  stop_at_gate: bool = option(
      False, 'End the run at the first evaluation whose actor passes the gate (its '
      'best.safetensors), before --total_steps.', group=RUN)
  threads: int = option(1, 'torch threads.', group=RUN)
  progress_every: float = option(5.0, 'Seconds between progress lines.', group=RUN)

  def __post_init__(self):
    for field in dataclasses.fields(self):
      object.__setattr__(self, field.name, _checked(field, getattr(self, field.name)))
    tasks.initial_speeds(self.initial_speed, self.initial_speed_range or None)
    checks.nonnegative('fall_penalty', self.fall_penalty, 'reward units')
    checks.probability('actor_average_rate', self.actor_average_rate)
    if self.crossq and self.critic_layer_norm:
      raise ValueError('crossq normalises its critics by batch: not with critic_layer_norm')
    if self.stop_at_gate and not self.gate:
      raise ValueError('stop_at_gate ends a run at its first gate pass: it needs the gate')
    for name in ('n_step', 'updates_per_step'):
      value = getattr(self, name)
      if not (isinstance(value, int) and value >= 1):
        raise ValueError(f'{name} must be an integer >= 1, got {value!r}')

  def recorded(self):
    """The options that the checkpoint's config and the policy sidecar hold, as JSON values."""
    values = {name: getattr(self, name) for name, field in FIELDS.items()
              if field.metadata['group'] != RUN}
    return {name: list(v) if isinstance(v, tuple) else v for name, v in values.items()}

  def task_options(self):
    """The task options of every environment of the run (`TASK_OPTIONS`)."""
    return {name: getattr(self, name) for name in TASK_OPTIONS}


def _checked(field, value):
  """`value` of a `RunOptions` field, checked: one of its choices, if it has them; for a tuple
  field, a range () or two numbers low <= high, as a tuple of floats. Raises ValueError naming
  the option."""
  choices = field.metadata['choices']
  if choices and value not in choices:
    raise ValueError(f'{field.name} must be one of {choices}, got {value!r}')
  if field.type is not tuple:
    return value
  try:
    numbers = tuple(float(v) for v in value)
  except (TypeError, ValueError):
    numbers = None
  if numbers is None or numbers and (len(numbers) != 2 or numbers[0] > numbers[1]):
    raise ValueError(f'{field.name} is two numbers low,high with low <= high; got {value!r}')
  return numbers


FIELDS = {field.name: field for field in dataclasses.fields(RunOptions)}
# The options that are task options of every environment of the run (the body, the start and
# the reward's reading), which experiments read back from a policy's sidecar.
TASK_OPTIONS = tuple(name for name in FIELDS if name in suite.COMMON_TASK_KWARGS)
SPEED_OPTIONS = frozenset(name for name, field in FIELDS.items()
                          if field.metadata['group'] == SPEED)

# §2.3 and Table 2 read literally, where the project's recipe (the defaults above) differs.
# Why each default differs, and the study that chose it: BUILD_NOTES, "The recipe's studies in
# one table" and "Time to the gate".
PAPER = dict(total_steps=10_000_000, curriculum='paper', phase_ends=(), symmetry='reward',
             forward_threshold=0.0, low_command_probability=0.0, step_height_range=(),
             initial_speed_range=(), lp3_omega_v_range=(), command_switch_probability=0.0,
             command_switch_from='LP1', fall_penalty=0.0, actor_average_rate=0.0,
             lr=Config.actor_lr)
# The defaults with the paper's learning rate and LP3 from 600k steps: the recipe of the
# shipped policy and of the time-to-gate screens.
LP3_AT_600K = dict(lr=Config.actor_lr, phase_ends=(150_000, 600_000))
RECIPES = {'default': {}, 'paper': PAPER, 'lp3_at_600k': LP3_AT_600K}


def recipe(name, total_steps=None):
  """The recorded options of recipe `name` for a run of `total_steps` (default: the recipe's
  own). Its phase ends scale with the run's length, keeping each phase's share, as
  --curriculum=scaled scales Table 2's."""
  if name not in RECIPES:
    raise ValueError(f'unknown recipe {name!r}; valid: {sorted(RECIPES)}')
  values = {**{n: f.default for n, f in FIELDS.items() if f.metadata['group'] != RUN},
            **RECIPES[name]}
  if total_steps is not None:
    scale = total_steps / values['total_steps']
    values['total_steps'] = total_steps
    values['phase_ends'] = tuple(round(end * scale) for end in values['phase_ends'])
  return values


def from_recorded(config):
  """The `RunOptions` of a recorded config: options it lacks (written before they existed)
  take the paper's value, which is what those runs did."""
  return RunOptions(**{**recipe('paper'), **{name: config[name] for name in FIELDS
                                             if name in config
                                             and FIELDS[name].metadata['group'] != RUN}})


def define_flags(flag_values):
  """One flag per `RunOptions` field, with its default and help, and --recipe."""
  from absl import flags  # pylint: disable=g-import-not-at-top
  flags.DEFINE_enum('recipe', 'default', list(RECIPES),
                    "default: the project's recipe, the defaults below; paper: §2.3 and Table 2 "
                    "read literally; lp3_at_600k: the defaults with the paper's learning rate "
                    'and LP3 from 600k steps. Each option names its values in the other '
                    'recipes; a flag given overrides its recipe.', flag_values=flag_values)
  for name, field in FIELDS.items():
    meta = field.metadata
    help_text = meta['help']
    named = [f'--recipe={recipe_name}: {_flag_text(values[name]) or "empty"}'
             for recipe_name, values in RECIPES.items() if name in values]
    if named:
      help_text += f' [{"; ".join(named)}]'
    kwargs = dict(name=name, default=field.default, help=help_text, flag_values=flag_values)
    if meta['choices']:
      flags.DEFINE_enum(enum_values=list(meta['choices']), **kwargs)
    elif field.type is tuple:
      flags.DEFINE_list(**{**kwargs, 'default': _flag_text(field.default)})
    else:
      define = {bool: flags.DEFINE_bool, int: flags.DEFINE_integer, float: flags.DEFINE_float,
                Optional[float]: flags.DEFINE_float, str: flags.DEFINE_string,
                Optional[str]: flags.DEFINE_string}[field.type]
      define(**kwargs)


def _flag_text(value):
  """`value` as a flag writes it: a range as 'low,high' ('' when empty)."""
  if isinstance(value, tuple):
    return ','.join(f'{v:g}' for v in value)
  return f'{value:g}' if isinstance(value, float) else str(value)


def from_flags(flag_values, recorded=None):
  """The `RunOptions` of parsed flags: every flag that was set, over the `recorded` config of
  the run being resumed if given, else over the recipe's values."""
  if recorded is not None:
    base = dataclasses.asdict(from_recorded(recorded))
  else:
    total_steps = flag_values['total_steps']
    base = recipe(flag_values.recipe,
                  None if total_steps.using_default_value else total_steps.value)
    if not flag_values['initial_speed'].using_default_value:
      # A start speed given replaces the recipe's range of start speeds: they exclude each other.
      base['initial_speed_range'] = ()
  values = {}
  for name, field in FIELDS.items():
    flag = flag_values[name]
    given = not flag.using_default_value  # on the command line, or set in code
    if given or field.metadata['group'] == RUN or name not in base:
      values[name] = flag.value
    else:
      values[name] = base[name]
  return RunOptions(**values)
