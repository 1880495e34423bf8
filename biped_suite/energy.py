"""Mechanical energy of the biped, E_t of Eq. 2: kinetic + gravitational + elastic [J]."""

import collections

import mujoco
import numpy as np

from biped_suite import model_cache

Energies = collections.namedtuple('Energies', ['kinetic', 'potential', 'elastic', 'total'])


class _Springs:
  """The elastic elements of a compiled model: joint springs and tendon springs."""

  def __init__(self, model):
    one_dof = np.isin(model.jnt_type, (mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE))
    joints = np.flatnonzero(one_dof & (model.jnt_stiffness > 0))
    self.qpos_adr = model.jnt_qposadr[joints]
    self.joint_stiffness = model.jnt_stiffness[joints].copy()
    self.joint_reference = model.qpos_spring[self.qpos_adr].copy()
    tendons = np.flatnonzero(model.tendon_stiffness > 0)
    self.tendons = tendons
    self.tendon_stiffness = model.tendon_stiffness[tendons].copy()
    self.tendon_deadband = model.tendon_lengthspring[tendons].copy()  # (n, 2): lower, upper


_springs = model_cache.per_model(_Springs)


def energies(physics):
  """Kinetic, gravitational potential, elastic and total energy [J] of `physics`' current state.

  Works on any dm_control `Physics` whose position- and velocity-dependent quantities are up to
  date (true after `physics.step()` and `physics.forward()`). Potential energy is measured from
  z = 0; elastic energy sums every joint spring (hips, wobbling mass, leg contraction) and every
  tendon spring (k2 coupling, and the leg-to-leg hip spring when chosen).
  """
  model, data = physics.model.ptr, physics.data.ptr
  springs = _springs(model)
  m_qvel = np.empty(model.nv)
  mujoco.mj_mulM(model, data, m_qvel, data.qvel)
  kinetic = 0.5 * float(data.qvel @ m_qvel)
  potential = -float(model.body_mass @ (data.xipos @ model.opt.gravity))
  stretch = data.qpos[springs.qpos_adr] - springs.joint_reference
  elastic = 0.5 * float(springs.joint_stiffness @ stretch**2)
  length = data.ten_length[springs.tendons]
  lower, upper = springs.tendon_deadband[:, 0], springs.tendon_deadband[:, 1]
  tendon_stretch = np.where(length < lower, length - lower, np.maximum(length - upper, 0.0))
  elastic += 0.5 * float(springs.tendon_stiffness @ tendon_stretch**2)
  return Energies(kinetic, potential, elastic, kinetic + potential + elastic)
