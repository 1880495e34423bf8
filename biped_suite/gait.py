"""Gait analysis of a rollout trace (§3.1, §3.3, §3.5): phases, steps, gait class, energetics.

Definitions (the paper's, made precise in BUILD_NOTES.md):
- contact of a foot: MuJoCo's contact, debounced: a spell on or off the ground shorter than
  MIN_SPELL control steps between two spells of the other kind is chatter and takes their
  value (a foot that bounces for 10 ms mid-stance stays down; a 10 ms touch in swing is no step).
- phase of a sample: 'R' / 'L' single stance, 'DS' both feet down, 'F' flight.
- touchdown: a foot's contact goes from False to True; a step starts at every touchdown.
- gait cycle: from one right-foot touchdown to the next.
- DS (F) phases are periodic when every analysed cycle contains DS (F) and the per-cycle DS (F)
  ratio varies little (coefficient of variation <= PERIODIC_CV).
- walk: periodic DS and (almost) no F; run: periodic F and (almost) no DS; transient otherwise.
"""

import dataclasses

import numpy as np

from biped_suite.walker import LEG_LENGTH, TOTAL_MASS as MASS

GRAVITY = 9.81            # g [m/s²]
PERIODIC_CV = 0.35        # largest coefficient of variation of a periodic per-cycle ratio
ABSENT_FRACTION = 0.01    # a phase below this fraction of all samples counts as absent
MIN_CYCLES = 3            # fewer complete cycles than this: the gait cannot be classed
MIN_SPELL = 2             # shorter contact / airborne spells of one foot are chatter [control steps]
GAITS = ('walk', 'run', 'transient', 'none')


def debounce(contact, min_spell=MIN_SPELL):
  """A (N,) bool contact signal whose inner spells shorter than `min_spell` samples take the
  value of their neighbours: first short gaps in contact are filled, then short touches are
  dropped. Spells at either end of the signal are kept."""
  contact = np.array(contact, bool)
  for value in (False, True):
    change = np.flatnonzero(contact[1:] != contact[:-1]) + 1
    bounds = np.concatenate([[0], change, [len(contact)]])
    for start, end in zip(bounds[1:-2], bounds[2:-1]):  # inner spells only
      if contact[start] == value and end - start < min_spell:
        contact[start:end] = not value
  return contact


def phases(contacts):
  """(N,) array of 'R', 'L', 'DS', 'F' from (N, 2) bool contacts (right, left), debounced."""
  contacts = np.asarray(contacts, bool)
  right, left = debounce(contacts[:, 0]), debounce(contacts[:, 1])
  return np.where(right & left, 'DS', np.where(right, 'R', np.where(left, 'L', 'F')))


def touchdowns(contact):
  """Indices where a (N,) bool contact signal, debounced, goes from False to True."""
  contact = debounce(contact)
  return np.flatnonzero(~contact[:-1] & contact[1:]) + 1


def steps(contacts):
  """Sorted touchdown indices of either foot: the start of every step."""
  contacts = np.asarray(contacts, bool)
  return np.sort(np.concatenate([touchdowns(contacts[:, 0]), touchdowns(contacts[:, 1])]))


def cycle_ratios(contacts):
  """(DS ratio, F ratio) per gait cycle (right touchdown to right touchdown), two (C,) arrays."""
  labels = phases(contacts)
  starts = touchdowns(np.asarray(contacts, bool)[:, 0])
  ds, flight = [], []
  for a, b in zip(starts, starts[1:]):
    cycle = labels[a:b]
    ds.append(np.mean(cycle == 'DS'))
    flight.append(np.mean(cycle == 'F'))
  return np.array(ds), np.array(flight)


def _periodic(ratios):
  if len(ratios) < MIN_CYCLES or np.any(ratios == 0):
    return False
  return bool(np.std(ratios) <= PERIODIC_CV * np.mean(ratios))


def classify(contacts):
  """'walk', 'run', 'transient', or 'none' (fewer than MIN_CYCLES gait cycles)."""
  ds, flight = cycle_ratios(contacts)
  if len(ds) < MIN_CYCLES:
    return 'none'
  labels = phases(contacts)
  has_ds = np.mean(labels == 'DS') >= ABSENT_FRACTION
  has_flight = np.mean(labels == 'F') >= ABSENT_FRACTION
  if _periodic(ds) and not has_flight:
    return 'walk'
  if _periodic(flight) and not has_ds:
    return 'run'
  return 'transient'


def mean_speed(x, time):
  """Average forward speed over the distance covered: Δx / Δt [m/s]."""
  return float((x[-1] - x[0]) / (time[-1] - time[0]))


def froude(speed, leg_length=LEG_LENGTH):
  """Fr = ẋ / √(g·l) of a `speed` ẋ [m/s] and `leg_length` l [m], as §3.3 defines it (the
  usual Froude number is its square)."""
  return speed / np.sqrt(GRAVITY * leg_length)


def cost_of_transport(force, h_dot, dt, distance, mass=MASS):
  """Eq. 8: Σ_j ∫ max(F_j·ḣ_j, 0) dt / (m·g·Δx), from (N, 2) forces [N] and rates [m/s],
  the step `dt` [s], the `distance` Δx [m] and the `mass` m [kg]."""
  positive_work = np.sum(np.maximum(np.asarray(force) * np.asarray(h_dot), 0.0)) * dt
  return float(positive_work / (mass * GRAVITY * distance))


def variation_of_energy(total_energy, distance, mass=MASS):
  """Eq. 9: Σ_t |E_t − E_{t−1}| / (m·g·Δx), the `total_energy` E's [J] summed absolute change
  over the `distance` Δx [m], for the `mass` m [kg]."""
  return float(np.sum(np.abs(np.diff(total_energy))) / (mass * GRAVITY * distance))


def kinetic_potential_correlation(kinetic, potential, contacts):
  """Pearson correlation of kinetic and potential energy over single-stance samples.

  Negative: out of phase (walking, inverted pendulum); positive: in phase (running, §3.1).
  NaN when there are fewer than 3 single-stance samples.
  """
  labels = phases(contacts)
  single = (labels == 'R') | (labels == 'L')
  if single.sum() < 3:
    return float('nan')
  return float(np.corrcoef(np.asarray(kinetic)[single], np.asarray(potential)[single])[0, 1])


def steps_to_converge(contacts, start, gait):
  """Steps from sample `start` until every later step has the phase pattern of `gait`.

  A walking step contains DS and no F; a running step contains F and no DS. Returns the number
  of steps taken from `start` up to the first step of the settled run of such steps, or None
  when the last step still does not match.
  """
  if gait not in ('walk', 'run'):
    raise ValueError(f"gait must be 'walk' or 'run', got {gait!r}")
  labels = phases(contacts)
  bounds = steps(contacts)
  bounds = bounds[bounds >= start]
  want, avoid = ('DS', 'F') if gait == 'walk' else ('F', 'DS')
  matches = []
  for a, b in zip(bounds, bounds[1:]):
    step = labels[a:b]
    matches.append(bool(np.any(step == want) and not np.any(step == avoid)))
  if not matches or not matches[-1]:
    return None
  settled = len(matches)
  while settled > 0 and matches[settled - 1]:
    settled -= 1
  return settled


@dataclasses.dataclass
class Summary:
  """The §3 measures of one trace."""
  distance: float                       # [m] of hip x covered
  duration: float                       # [s]
  mean_speed: float                     # [m/s]
  froude: float                         # Fr = ẋ / √(g·l), dimensionless
  ds_ratio: float                       # mean double-support share of a gait cycle
  f_ratio: float                        # mean flight share of a gait cycle
  gait: str                             # `classify`: 'walk', 'run', 'transient' or 'none'
  cost_of_transport: float              # Eq. 8, dimensionless
  variation_of_energy: float            # Eq. 9, dimensionless
  kinetic_potential_correlation: float  # Pearson r of kinetic and potential energy, single stance
  steps: int                            # touchdowns counted by `steps`


def summarise(trace, skip=0.0):
  """`Summary` of a `biped_suite.trace.Trace`, ignoring its first `skip` seconds (start-up)."""
  keep = trace.time >= trace.time[0] + skip
  if keep.sum() < 2:
    raise ValueError(f'the trace is shorter than skip = {skip} s')
  time, x = trace.time[keep], trace.x[keep]
  contacts = trace.contacts[keep]
  dt = float(np.median(np.diff(time)))
  distance = float(x[-1] - x[0])
  ds, flight = cycle_ratios(contacts)
  speed = mean_speed(x, time)
  if distance > 0:  # the work of the N − 1 control steps that cover the distance
    cot = cost_of_transport(trace.force[keep][1:], trace.h_dot[keep][1:], dt, distance)
    voe = variation_of_energy(trace.energy('total')[keep], distance)
  else:  # per metre is undefined without progress
    cot = voe = float('nan')
  return Summary(
      distance=distance, duration=float(time[-1] - time[0]), mean_speed=speed,
      froude=float(froude(speed)),
      ds_ratio=float(np.mean(ds)) if len(ds) else float('nan'),
      f_ratio=float(np.mean(flight)) if len(flight) else float('nan'),
      gait=classify(contacts),
      cost_of_transport=cot, variation_of_energy=voe,
      kinetic_potential_correlation=kinetic_potential_correlation(
          trace.energy('kinetic')[keep], trace.energy('potential')[keep], contacts),
      steps=int(len(steps(contacts))))
