"""The passive biped of §2.1 as a composer entity.

The MJCF lives in `xml/passive_biped.xml`; this module adds what the model file cannot say:
the observables of the paper's state s_t, the initial pose, and the hip-spring option.
"""

import os

import numpy as np
from dm_control import composer, mjcf
from dm_control.composer.observation import observable

from biped_suite import checks, signals
from biped_suite.observation import STATE_NAMES


def _xml_path(filename):
  """`xml/filename`: inside the installed package, or beside it in a source checkout."""
  here = os.path.dirname(os.path.abspath(__file__))
  for folder in (os.path.join(here, 'xml'), os.path.join(here, os.pardir, 'xml')):
    path = os.path.join(folder, filename)
    if os.path.exists(path):
      return os.path.normpath(path)
  raise FileNotFoundError(f'{filename} is neither in {here}/xml nor in the source tree xml/')


XML_PATH = _xml_path('passive_biped.xml')

LEG_LENGTH = 0.8          # l, hip axis to sole at h = d = 0 [m].
FOOT_RADIUS = LEG_LENGTH / 3  # r, radius of the arc-shaped foot [m].
FOOT_SPHERE_RADIUS = 0.012    # radius of each of the 20 spheres that make the arc [m].
ACTUATOR_FORCE = 600.0    # F, the largest force of each linear actuator [N].
TOTAL_MASS = 40.0         # m_hip + 2·(m_thigh + m_tibia + m_foot) [kg].
HIP_SPRINGS = ('leg_to_hip', 'leg_to_leg')

def standing_height(phi):
  """Hip height [m] at which an arc foot at leg angle `phi` [rad] touches flat ground (h = d = 0)."""
  return (LEG_LENGTH - FOOT_RADIUS) * np.cos(phi) + FOOT_RADIUS


class PassiveBiped(composer.Entity):
  """The underactuated biped: passive spring-loaded hips, one linear actuator per leg."""

  def _build(self, name='passive_biped', hip_spring='leg_to_hip', k_hip=None, c_hip=None):
    """Builds the walker.

    Args:
      name: the MJCF model name, the prefix of every element in the compiled model.
      hip_spring: 'leg_to_hip' puts k_hip, c_hip between each leg and the hip segment (the
        default; it keeps the unactuated hip segment upright); 'leg_to_leg' puts them on a fixed
        tendon on phi_r - phi_l instead.
      k_hip: hip spring stiffness [N·m/rad]; None: the model file's (Table 1: 25).
      c_hip: hip damping [N·m·s/rad]; None: the model file's (Table 1: 2).
    """
    if hip_spring not in HIP_SPRINGS:
      raise ValueError(f'hip_spring must be one of {HIP_SPRINGS}, got {hip_spring!r}')
    for label, value, unit in (('k_hip', k_hip, 'N·m/rad'), ('c_hip', c_hip, 'N·m·s/rad')):
      if value is not None:
        checks.nonnegative(label, value, unit)
    self._mjcf_root = mjcf.from_path(XML_PATH)
    self._mjcf_root.model = name
    self.hip_spring = hip_spring
    self._actuators = tuple(self._mjcf_root.find_all('actuator'))
    self._joints = tuple(self._mjcf_root.find_all('joint'))
    hip = self._mjcf_root.find('default', 'hip').joint
    stiffness = hip.stiffness if k_hip is None else float(k_hip)
    damping = hip.damping if c_hip is None else float(c_hip)
    hip.stiffness, hip.damping = stiffness, damping
    if hip_spring == 'leg_to_leg':
      hip.stiffness, hip.damping = 0, 0
      tendon = self._mjcf_root.tendon.add('fixed', name='hip_spring', stiffness=stiffness,
                                          damping=damping, springlength=[0, 0])
      tendon.add('joint', joint='hip_r', coef=1)
      tendon.add('joint', joint='hip_l', coef=-1)

  def _build_observables(self):
    return PassiveBipedObservables(self)

  @property
  def mjcf_model(self):
    return self._mjcf_root

  @property
  def actuators(self):
    return self._actuators

  @property
  def root_body(self):
    return self._mjcf_root.find('body', 'hip')

  def joint(self, name):
    return self._mjcf_root.find('joint', name)

  def set_pose(self, physics, phi_split, speed):
    """Puts the walker in its initial state.

    Both legs at h = d = w = 0, legs split symmetrically by `phi_split` [rad] (right leg forward),
    the hip upright at the height where both feet touch flat ground, moving forward at `speed`
    [m/s].
    """
    values = {
        'root_x': 0.0, 'root_z': standing_height(phi_split) + 1e-3, 'root_pitch': 0.0,
        'hip_r': phi_split, 'hip_l': -phi_split,
    }
    joints = physics.bind(self._joints)
    joints.qpos = 0.0
    joints.qvel = 0.0
    for name, value in values.items():
      physics.bind(self.joint(name)).qpos = value
    physics.bind(self.joint('root_x')).qvel = speed

  def apply_action(self, physics, action, random_state):
    del random_state
    physics.bind(self.actuators).ctrl = action


def _joint_observable(field, joint):
  """An observable of shape (1,): the MjData `field` ('qpos' or 'qvel') of the joint `joint`."""
  return observable.Generic(signals.joint_reader(field, joint))


class PassiveBipedObservables(composer.Observables):
  """The walker's part of s_t: one observable per state variable, each of shape (1,), read
  through `biped_suite.signals`."""

  @property
  def proprioception(self):
    """The walker's 13 states of s_t, in §2.3.1's order (`STATE_NAMES` but ω_v)."""
    return [getattr(self, name) for name in STATE_NAMES[:-1]]

  @composer.observable
  def x_dot(self):
    """Horizontal hip velocity [m/s]."""
    return _joint_observable('qvel', 'root_x')

  @composer.observable
  def theta(self):
    """Hip segment pitch [rad], positive leaning forward."""
    return _joint_observable('qpos', 'root_pitch')

  @composer.observable
  def theta_dot(self):
    """Hip segment pitch rate [rad/s]."""
    return _joint_observable('qvel', 'root_pitch')

  @composer.observable
  def h_r(self):
    """Right thigh displacement along the leg [m], positive extending the leg."""
    return _joint_observable('qpos', 'thigh_slide_r')

  @composer.observable
  def h_r_dot(self):
    """Right thigh displacement rate [m/s]."""
    return _joint_observable('qvel', 'thigh_slide_r')

  @composer.observable
  def h_l(self):
    """Left thigh displacement along the leg [m], positive extending the leg."""
    return _joint_observable('qpos', 'thigh_slide_l')

  @composer.observable
  def h_l_dot(self):
    """Left thigh displacement rate [m/s]."""
    return _joint_observable('qvel', 'thigh_slide_l')

  @composer.observable
  def phi_r(self):
    """Right leg angle to the hip segment [rad], positive with the foot forward."""
    return _joint_observable('qpos', 'hip_r')

  @composer.observable
  def phi_r_dot(self):
    """Right leg angular rate [rad/s]."""
    return _joint_observable('qvel', 'hip_r')

  @composer.observable
  def phi_l(self):
    """Left leg angle to the hip segment [rad], positive with the foot forward."""
    return _joint_observable('qpos', 'hip_l')

  @composer.observable
  def phi_l_dot(self):
    """Left leg angular rate [rad/s]."""
    return _joint_observable('qvel', 'hip_l')

  @composer.observable
  def d_r_dot(self):
    """Right leg contraction rate [m/s], positive shortening."""
    return _joint_observable('qvel', 'contraction_r')

  @composer.observable
  def d_l_dot(self):
    """Left leg contraction rate [m/s], positive shortening."""
    return _joint_observable('qvel', 'contraction_l')
