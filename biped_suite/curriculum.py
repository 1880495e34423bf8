"""Table 2 as data: the learning phases LP1–LP3 and their reward weights."""

import dataclasses
from typing import Optional

from biped_suite import checks
from biped_suite.rewards import RewardWeights


@dataclasses.dataclass(frozen=True)
class Phase:
  """A learning phase: it runs until `end_step` environment steps."""
  name: str
  end_step: int
  omega_v_range: tuple  # (low, high) of the per-episode command ω_v
  weights: RewardWeights
  # Share of episodes at the range's lowest ω_v instead of a uniform draw; 0 in Table 2.
  low_command_probability: float = 0.0
  # Share of episodes whose ω_v ramps once to a second draw (`commands.Uniform`); 0 in Table 2.
  command_switch_probability: float = 0.0
  # (low, high) [m/s] that each episode's start speed is drawn from, in place of the task's
  # own start (`tasks.Train`); None in Table 2.
  initial_speed_range: Optional[tuple] = None


@dataclasses.dataclass(frozen=True)
class Curriculum:
  """Consecutive phases; the last phase's `end_step` is the schedule's total length [steps]."""
  phases: tuple

  def __post_init__(self):
    if not self.phases:
      raise ValueError('a curriculum needs at least one phase')
    ends = [phase.end_step for phase in self.phases]
    if any(b <= a for a, b in zip(ends, ends[1:])) or ends[0] <= 0:
      raise ValueError(f'phase end steps must be positive and increasing, got {ends}')

  @property
  def total_steps(self):
    return self.phases[-1].end_step

  @property
  def names(self):
    return tuple(phase.name for phase in self.phases)

  def phase_at(self, step, total_steps=None):
    """The phase at environment step `step`.

    With `total_steps`, the schedule is stretched or shrunk to that length, keeping each phase's
    share; steps past the end stay in the last phase.
    """
    if step < 0:
      raise ValueError(f'step must be >= 0, got {step}')
    scale = 1.0 if total_steps is None else total_steps / self.total_steps
    for phase in self.phases:
      if step < phase.end_step * scale:
        return phase
    return self.phases[-1]

  def without(self, name):
    """The curriculum with phase `name` removed; the next phase starts where it started."""
    if name not in self.names:
      raise ValueError(f'no phase {name!r}; phases are {self.names}')
    kept = [phase for phase in self.phases if phase.name != name]
    if self.phases[-1].name == name:  # the new last phase runs to the old end.
      kept[-1] = dataclasses.replace(kept[-1], end_step=self.total_steps)
    return Curriculum(tuple(kept))

  def with_end_steps(self, end_steps):
    """The curriculum with its phases ending at `end_steps` [steps], one per phase in order."""
    if len(end_steps) != len(self.phases):
      raise ValueError(f'{len(self.phases)} phases need {len(self.phases)} end steps, got '
                       f'{end_steps}')
    if not all(float(step).is_integer() for step in end_steps):  # nor inf or nan
      raise ValueError(f'phase end steps must be whole steps, got {end_steps}')
    return Curriculum(tuple(dataclasses.replace(phase, end_step=int(step))
                            for phase, step in zip(self.phases, end_steps)))

  def with_omega_v_range(self, omega_v_range, names):
    """The curriculum with the ω_v range of the phases `names` replaced (Fig. 13C, D)."""
    return self._replaced(names, omega_v_range=checks.interval(
        'omega_v range', omega_v_range, lowest=0))

  def with_low_commands(self, probability, names):
    """The curriculum with a share `probability` of episodes at the lowest ω_v in the phases
    `names`."""
    return self._replaced(names, low_command_probability=checks.probability(
        'low command probability', probability))

  def with_command_switches(self, probability, names):
    """The curriculum with a share `probability` of switch episodes in the phases `names`."""
    return self._replaced(names, command_switch_probability=checks.probability(
        'command switch probability', probability))

  def with_initial_speeds(self, initial_speed_range, names):
    """The curriculum with each episode's start speed drawn from `initial_speed_range`
    (low, high) [m/s] in the phases `names`."""
    return self._replaced(names, initial_speed_range=checks.interval(
        'initial_speed_range', initial_speed_range, 'm/s'))

  def _replaced(self, names, **changes):
    unknown = set(names) - set(self.names)
    if unknown:
      raise ValueError(f'no phases {sorted(unknown)}; phases are {self.names}')
    return Curriculum(tuple(dataclasses.replace(phase, **changes) if phase.name in names
                            else phase for phase in self.phases))


_LP1_WEIGHTS = RewardWeights(omega_E=0.06, omega_l=0.2, omega_s=0.0, C1=1.0, C2=1.0, C3=0.5)
_LATER_WEIGHTS = RewardWeights(omega_E=0.2, omega_l=0.2, omega_s=0.15, C1=1.0, C2=1.0, C3=0.5)

PAPER = Curriculum((
    Phase('LP1', 500_000, (0.0, 1.0), _LP1_WEIGHTS),
    Phase('LP2', 3_000_000, (0.0, 1.0), _LATER_WEIGHTS),
    Phase('LP3', 10_000_000, (0.0, 2.5), _LATER_WEIGHTS),
))
