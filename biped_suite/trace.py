"""A rollout trace: the biped's signals at every control step, as numpy arrays."""

import dataclasses

import numpy as np

from biped_suite import signals

# Trace fields whose dtype is given, not left to numpy to infer from the recorded values.
_DTYPES = {'contacts': bool}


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
    energies: (N, 4) the `signals.Energies` fields: kinetic, potential, elastic, total.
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

  def energy(self, name):
    """(N,) energy [J] of the `signals.Energies` field `name` ('kinetic', ..., 'total')."""
    return self.energies[:, signals.Energies._fields.index(name)]


class Recorder:
  """Appends the physics' signals once per control step; `trace()` stacks them."""

  def __init__(self):
    self._samples = []  # one dict per control step: Trace field name -> value

  def record(self, physics, omega_v):
    """Appends `physics`' current signals and `omega_v`, the command the step's action was
    chosen under."""
    self._samples.append(dict(
        time=physics.time(), omega_v=omega_v, x=signals.hip_x(physics),
        x_dot=signals.x_dot(physics), theta=signals.theta(physics), phi=signals.phi(physics),
        h=signals.h(physics), h_dot=signals.h_dot(physics),
        contacts=signals.foot_contacts(physics), force=signals.actuator_forces(physics),
        energies=signals.energies(physics),
        thigh_com=signals.thigh_com_relative_to_hip(physics)))

  def trace(self):
    """The `Trace` of every sample recorded so far."""
    if not self._samples:
      raise ValueError('nothing recorded')
    return Trace(**{name: np.array([sample[name] for sample in self._samples],
                                   dtype=_DTYPES.get(name))
                    for name in self._samples[0]})
