"""A rollout trace: the biped's signals at every control step, as numpy arrays."""

import dataclasses

import numpy as np

from biped_suite import energy, signals

@dataclasses.dataclass
class Trace:
  """Per control step (N rows). Units: s, m, m/s, rad, N, J. Columns of pairs: (right, left).

  Attributes:
    time: (N,) simulation time.
    omega_v: (N,) command.
    x, x_dot, theta: (N,) hip position, speed, pitch.
    phi, h, h_dot: (N, 2) leg angles, thigh displacements and their rates.
    contacts: (N, 2) bool, foot on the ground.
    force: (N, 2) actuator forces F_a along the legs.
    energies: (N, 4) kinetic, potential, elastic, total.
    thigh_com: (N, 2, 2) thigh CoM (x, z) relative to the hip joint, per leg.
  """
  time: np.ndarray
  omega_v: np.ndarray
  x: np.ndarray
  x_dot: np.ndarray
  theta: np.ndarray
  phi: np.ndarray
  h: np.ndarray
  h_dot: np.ndarray
  contacts: np.ndarray
  force: np.ndarray
  energies: np.ndarray
  thigh_com: np.ndarray

  def __len__(self):
    return len(self.time)


class Recorder:
  """Appends the physics' signals once per control step; `trace()` stacks them."""

  def __init__(self):
    self._rows = []

  def record(self, physics, omega_v):
    self._rows.append((
        physics.time(), omega_v, *signals.kinematics(physics),
        signals.foot_contacts(physics), signals.actuator_forces(physics),
        tuple(energy.energies(physics)), signals.thigh_com_relative_to_hip(physics)))

  def trace(self):
    if not self._rows:
      raise ValueError('nothing recorded')
    columns = [np.array(c) for c in zip(*self._rows)]
    columns[8] = columns[8].astype(bool)
    return Trace(*columns)
