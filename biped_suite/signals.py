"""Every fact the suite reads about the biped's state, one named accessor each.

Each accessor takes a dm_control `Physics` (a composer task's `mjcf.Physics` or a suite one)
and reads its current state: positions and velocities are current after `physics.step()` or
`physics.forward()`. Model elements are found by name once per compiled model (the walker's
model-name prefix, 'passive_biped/' in the suite, may be absent, as in the bare XML) and kept
in one table, `_Elements`; the walker's observables read it through `joint_reader`. Per-leg
values are (right, left) arrays, in the order of `LEGS`.
"""

import collections

import mujoco
import numpy as np

from biped_suite import model_cache

LEGS = ('r', 'l')  # the name suffix of each leg's elements; the order of every (right, left) pair
BODY_JOINTS = ('root_x', 'root_pitch')            # the hip's horizontal slide and pitch hinge
LEG_JOINTS = ('hip', 'thigh_slide', 'contraction')  # one of each per leg, named '{joint}_{leg}'

Energies = collections.namedtuple('Energies', ['kinetic', 'potential', 'elastic', 'total'])

_COUNTS = {mujoco.mjtObj.mjOBJ_BODY: 'nbody', mujoco.mjtObj.mjOBJ_JOINT: 'njnt'}


def _find(model, objtype, name):
  """Id of the element `name`, with or without the walker's model-name prefix."""
  for i in range(getattr(model, _COUNTS[objtype])):
    full = mujoco.mj_id2name(model, objtype, i)
    if full == name or (full or '').endswith('/' + name):
      return i
  raise ValueError(f'the model has no {objtype.name} named {name!r}: is it the passive biped?')


class _Springs:
  """The elastic elements of a compiled model: every joint spring and tendon spring."""

  def __init__(self, model):
    one_dof = np.isin(model.jnt_type, (mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE))
    joints = np.flatnonzero(one_dof & (model.jnt_stiffness > 0))
    self.qpos_adr = model.jnt_qposadr[joints]
    self.joint_stiffness = model.jnt_stiffness[joints].copy()
    self.joint_reference = model.qpos_spring[self.qpos_adr].copy()
    self.tendons = np.flatnonzero(model.tendon_stiffness > 0)
    self.tendon_stiffness = model.tendon_stiffness[self.tendons].copy()
    self.tendon_deadband = model.tendon_lengthspring[self.tendons].copy()  # (n, 2): lower, upper


class _Elements:
  """Where the walker's joints, bodies, feet and springs are in one compiled model.

  `qpos_adr[joint]` and `dof_adr[joint]` are an address for a joint's name ('root_x',
  'hip_r', ...) and a (right, left) pair of addresses for a `LEG_JOINTS` name ('hip', ...).
  """

  def __init__(self, model):
    body, joint = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_JOINT
    names = BODY_JOINTS + tuple(f'{name}_{leg}' for name in LEG_JOINTS for leg in LEGS)
    ids = {name: _find(model, joint, name) for name in names}
    ids.update({name: np.array([ids[f'{name}_{leg}'] for leg in LEGS]) for name in LEG_JOINTS})
    self.qpos_adr = {name: model.jnt_qposadr[i] for name, i in ids.items()}
    self.dof_adr = {name: model.jnt_dofadr[i] for name, i in ids.items()}
    self.hip = _find(model, body, 'hip')
    self.thighs = np.array([_find(model, body, f'thigh_{leg}') for leg in LEGS])
    feet = [_find(model, body, f'foot_{leg}') for leg in LEGS]
    self.foot_geoms = [np.flatnonzero(model.geom_bodyid == foot) for foot in feet]
    walker_bodies = np.flatnonzero(model.body_rootid == model.body_rootid[self.hip])
    self.walker_geoms = np.flatnonzero(np.isin(model.geom_bodyid, walker_bodies))
    self.springs = _Springs(model)


_elements = model_cache.per_model(_Elements)


_ADDRESS_TABLES = {'qpos': 'qpos_adr', 'qvel': 'dof_adr'}  # MjData field -> `_Elements` table


def _address(physics, field, joint):
  """The address, or (right, left) addresses for a `LEG_JOINTS` name, of the joint `joint` in
  the MjData array `field` ('qpos' or 'qvel')."""
  return getattr(_elements(physics.model.ptr), _ADDRESS_TABLES[field])[joint]


def _joint(physics, field, joint):
  """MjData `field` ('qpos' or 'qvel') of the joint `joint`: a scalar, or a (right, left) copy
  for a `LEG_JOINTS` name."""
  return getattr(physics.data.ptr, field)[_address(physics, field, joint)]


def joint_reader(field, joint):
  """`read(physics)`: a (1,) copy of the MjData `field` ('qpos' or 'qvel') of the joint named
  `joint` ('root_x', 'hip_r', ...), for an observable.

  Composer reads the 13 observables of s_t every control step, so a reader keeps the MjData
  array and the joint's address while it is handed the same physics (BUILD_NOTES).
  """
  cache = [None, None, 0]  # MjData, its `field` array, the joint's address in it

  def read(physics):
    data = physics.data.ptr
    if cache[0] is not data:
      cache[:] = [data, getattr(data, field), _address(physics, field, joint)]
    i = cache[2]
    return cache[1][i:i + 1].copy()
  return read


def hip_x(physics):
  """Horizontal hip position x [m]."""
  return _joint(physics, 'qpos', 'root_x')


def x_dot(physics):
  """Horizontal hip velocity ẋ [m/s]."""
  return _joint(physics, 'qvel', 'root_x')


def theta(physics):
  """Hip segment pitch θ [rad], positive leaning forward."""
  return _joint(physics, 'qpos', 'root_pitch')


def phi(physics):
  """(right, left) leg angles φ to the hip segment [rad], positive with the foot forward."""
  return _joint(physics, 'qpos', 'hip')


def phi_dot(physics):
  """(right, left) leg angular rates φ̇ [rad/s]."""
  return _joint(physics, 'qvel', 'hip')


def h(physics):
  """(right, left) thigh displacements h along the leg [m], positive extending the leg."""
  return _joint(physics, 'qpos', 'thigh_slide')


def h_dot(physics):
  """(right, left) thigh displacement rates ḣ [m/s]."""
  return _joint(physics, 'qvel', 'thigh_slide')


def actuator_forces(physics):
  """(right, left) actuator forces F_a [N] along the legs, positive extending them."""
  return physics.data.ptr.qfrc_actuator[_elements(physics.model.ptr).dof_adr['thigh_slide']]


def foot_contacts(physics):
  """(right, left): whether each foot touches anything that is not the walker itself."""
  model, data = physics.model.ptr, physics.data.ptr
  elements = _elements(model)
  geoms = data.contact.geom[:data.ncon]
  external = ~np.isin(geoms, elements.walker_geoms)  # (ncon, 2)
  touching = []
  for foot in elements.foot_geoms:
    on_foot = np.isin(geoms, foot)
    touching.append(bool(np.any((on_foot[:, 0] & external[:, 1])
                                | (on_foot[:, 1] & external[:, 0]))))
  return tuple(touching)


def thigh_com_relative_to_hip(physics):
  """(2, 2) array: rows right, left; columns x, z [m] of each thigh's CoM minus the hip joint."""
  elements = _elements(physics.model.ptr)
  data = physics.data.ptr
  return (data.xipos[elements.thighs] - data.xpos[elements.hip])[:, [0, 2]]


def energies(physics):
  """`Energies`: kinetic, gravitational potential, elastic and total energy [J], E_t of Eq. 2.

  Potential energy is measured from z = 0; elastic energy sums every joint spring (hips,
  wobbling mass, leg contraction) and every tendon spring (k2 coupling, and the leg-to-leg hip
  spring when chosen).
  """
  model, data = physics.model.ptr, physics.data.ptr
  springs = _elements(model).springs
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
