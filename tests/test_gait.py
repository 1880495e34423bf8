"""Gait analysis on synthetic traces with known answers."""

import numpy as np
import pytest

from biped_suite import gait

DT = 0.01


def periodic_contacts(pattern, cycles):
  """Contacts repeating `pattern`, a list of (phase, samples) per gait cycle."""
  code = {'R': (1, 0), 'L': (0, 1), 'DS': (1, 1), 'F': (0, 0)}
  cycle = [code[p] for p, n in pattern for _ in range(n)]
  return np.array(cycle * cycles, bool)


# Walking: R stance, DS, L stance, DS. Running: R stance, F, L stance, F.
WALK = [('DS', 10), ('R', 30), ('DS', 10), ('L', 30)]
RUN = [('R', 20), ('F', 10), ('L', 20), ('F', 10)]


def test_phases_events_and_steps():
  contacts = periodic_contacts(WALK, 3)
  labels = gait.phases(contacts)
  assert list(labels[:11]) == ['DS'] * 10 + ['R']
  # The left foot touches down at the start of each second DS; the right at each first DS.
  np.testing.assert_array_equal(gait.touchdowns(contacts[:, 1]), [40, 120, 200])
  np.testing.assert_array_equal(gait.steps(contacts), [40, 80, 120, 160, 200])


def test_ratios_and_classes_of_walking_running_and_transient_gaits():
  walk = periodic_contacts(WALK, 5)
  ds, flight = gait.cycle_ratios(walk)
  np.testing.assert_allclose(ds, 0.25)
  np.testing.assert_allclose(flight, 0.0)
  assert gait.classify(walk) == 'walk'
  run = periodic_contacts(RUN, 5)
  ds, flight = gait.cycle_ratios(run)
  np.testing.assert_allclose(flight, 1 / 3)
  assert gait.classify(run) == 'run'
  # Alternate walking and running cycles: both DS and F, neither periodic.
  mixed = np.concatenate([periodic_contacts(WALK, 1), periodic_contacts(RUN, 1)] * 3)
  assert gait.classify(mixed) == 'transient'
  # Standing in double stance: no cycles at all.
  assert gait.classify(np.ones((500, 2), bool)) == 'none'


def test_contact_chatter_is_not_a_step_or_a_flight():
  clean = periodic_contacts(RUN, 5)
  chatter = clean.copy()
  chatter[5, 0] = False     # the right foot leaves the ground for one sample mid-stance
  chatter[45, 0] = True     # and touches it for one sample in swing
  chatter[0, 1] = True      # a spell at the very start is kept as it is
  np.testing.assert_array_equal(gait.debounce(chatter[:, 0]), clean[:, 0])
  np.testing.assert_array_equal(gait.debounce(chatter[:, 1]), chatter[:, 1])
  np.testing.assert_array_equal(gait.steps(chatter[1:]), gait.steps(clean[1:]))
  assert gait.classify(chatter) == gait.classify(clean) == 'run'
  # Two samples are a spell: a real 20 ms flight of one foot stays.
  twice = clean.copy()
  twice[5:7, 0] = False
  assert len(gait.touchdowns(twice[:, 0])) == len(gait.touchdowns(clean[:, 0])) + 1


def test_speed_froude_cost_of_transport_and_variation_of_energy():
  time = np.arange(101) * DT
  x = 0.5 * time
  assert gait.mean_speed(x, time) == pytest.approx(0.5)
  assert gait.froude(np.sqrt(9.81 * 0.8)) == pytest.approx(1.0)
  # 100 N pushing at 0.1 m/s for 1 s on one leg, the other pulling (negative work, ignored).
  force = np.tile([100.0, -100.0], (100, 1))
  h_dot = np.tile([0.1, 0.1], (100, 1))
  assert gait.cost_of_transport(force, h_dot, DT, distance=2.0) == pytest.approx(
      10.0 / (40 * 9.81 * 2.0))
  energy = np.array([100.0, 103.0, 101.0, 101.0, 105.0])
  assert gait.variation_of_energy(energy, distance=1.0) == pytest.approx(9.0 / (40 * 9.81))


def test_kinetic_potential_phase_relation():
  contacts = periodic_contacts(WALK, 4)
  t = np.arange(len(contacts)) * DT
  wave = np.sin(2 * np.pi * t / 0.4)
  assert gait.kinetic_potential_correlation(wave, -wave, contacts) == pytest.approx(-1.0)
  assert gait.kinetic_potential_correlation(wave, 2 * wave, contacts) == pytest.approx(1.0)
  assert np.isnan(gait.kinetic_potential_correlation(wave, wave, np.ones_like(contacts)))


def test_steps_to_converge_counts_steps_after_the_change():
  walk, run = periodic_contacts(WALK, 4), periodic_contacts(RUN, 4)
  contacts = np.concatenate([walk, run])
  start = len(walk)
  # The boundary step (walk's last DS into run's R) is not a running step; then all are.
  settled = gait.steps_to_converge(contacts, start, 'run')
  assert settled == 0
  # Touchdowns at 40, 80, ..., 280 start the 7 walking steps before the run's first at 320.
  assert gait.steps_to_converge(contacts, 0, 'run') == 7
  assert gait.steps_to_converge(walk, 0, 'run') is None
  with pytest.raises(ValueError):
    gait.steps_to_converge(walk, 0, 'hop')
