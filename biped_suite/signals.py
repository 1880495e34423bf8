"""Per-step signals of the biped read from a compiled model, for gait and energy analysis."""

import mujoco
import numpy as np

from biped_suite import model_cache
from biped_suite.walker import LEGS


def _find(model, objtype, name):
  """Id of the element `name`, with or without the walker's model-name prefix."""
  for i in range(getattr(model, {mujoco.mjtObj.mjOBJ_BODY: 'nbody',
                                 mujoco.mjtObj.mjOBJ_JOINT: 'njnt'}[objtype])):
    full = mujoco.mj_id2name(model, objtype, i)
    if full == name or (full or '').endswith('/' + name):
      return i
  raise ValueError(f'the model has no {objtype.name} named {name!r}: is it the passive biped?')


class _Indices:
  """Where the walker's feet, thighs, hip and thigh slides are in a compiled model."""

  def __init__(self, model):
    body = mujoco.mjtObj.mjOBJ_BODY
    joint = mujoco.mjtObj.mjOBJ_JOINT
    self.hip = _find(model, body, 'hip')
    self.thighs = np.array([_find(model, body, f'thigh_{leg}') for leg in LEGS])
    feet = [_find(model, body, f'foot_{leg}') for leg in LEGS]
    self.foot_geoms = [np.flatnonzero(model.geom_bodyid == foot) for foot in feet]
    walker_bodies = np.flatnonzero(model.body_rootid == model.body_rootid[self.hip])
    self.walker_geoms = np.flatnonzero(np.isin(model.geom_bodyid, walker_bodies))
    slides = [_find(model, joint, f'thigh_slide_{leg}') for leg in LEGS]
    self.h_dof = model.jnt_dofadr[slides]
    planar = [_find(model, joint, name) for name in ('root_x', 'root_pitch')]
    hips = [_find(model, joint, f'hip_{leg}') for leg in LEGS]
    joints = planar + hips + slides
    self.kinematic_qpos = model.jnt_qposadr[joints]
    self.kinematic_dof = model.jnt_dofadr[joints]


_indices = model_cache.per_model(_Indices)


def foot_contacts(physics):
  """(right, left): whether each foot touches anything that is not the walker itself."""
  model, data = physics.model.ptr, physics.data.ptr
  indices = _indices(model)
  geoms = data.contact.geom[:data.ncon]
  external = ~np.isin(geoms, indices.walker_geoms)  # (ncon, 2)
  touching = []
  for foot in indices.foot_geoms:
    on_foot = np.isin(geoms, foot)
    touching.append(bool(np.any((on_foot[:, 0] & external[:, 1]) | (on_foot[:, 1] & external[:, 0]))))
  return tuple(touching)


def thigh_com_relative_to_hip(physics):
  """(2, 2) array: rows right, left; columns x, z [m] of each thigh's CoM minus the hip joint."""
  indices = _indices(physics.model.ptr)
  data = physics.data.ptr
  return (data.xipos[indices.thighs] - data.xpos[indices.hip])[:, [0, 2]]


def actuator_forces(physics):
  """(right, left) actuator force F_a [N] along the leg, positive extending it."""
  return physics.data.ptr.qfrc_actuator[_indices(physics.model.ptr).h_dof].copy()


def kinematics(physics):
  """(x [m], ẋ [m/s], θ [rad], φ (right, left) [rad], h (right, left) [m], ḣ (right, left)
  [m/s]) of the hip and legs."""
  indices = _indices(physics.model.ptr)
  data = physics.data.ptr
  qpos, qvel = data.qpos[indices.kinematic_qpos], data.qvel[indices.kinematic_dof]
  return qpos[0], qvel[0], qpos[1], qpos[2:4].copy(), qpos[4:6].copy(), qvel[4:6].copy()


def h_dot(physics):
  """(right, left) thigh displacement rate ḣ [m/s]."""
  return physics.data.ptr.qvel[_indices(physics.model.ptr).h_dof].copy()
