"""Table 1 read back from the compiled model."""

import mujoco
import numpy as np
import pytest

from biped_suite import suite, walker

PREFIX = 'passive_biped/'


@pytest.fixture(scope='module', params=['leg_to_hip', 'leg_to_leg'])
def physics(request):
  env = suite.load('passive_biped', 'walk', task_kwargs={'hip_spring': request.param})
  env.reset()
  yield env.physics  # `env` stays alive (its physics is a weak proxy) until the module ends.


def body_mass(physics, name):
  return physics.named.model.body_mass[PREFIX + name]


def test_masses_match_table_1(physics):
  assert body_mass(physics, 'hip') == pytest.approx(20.0)
  for leg in 'rl':
    assert body_mass(physics, f'thigh_{leg}') == pytest.approx(6.0)
    assert body_mass(physics, f'tibia_{leg}') == pytest.approx(3.0)
    assert body_mass(physics, f'foot_{leg}') == pytest.approx(1.0)
  assert physics.model.body_mass.sum() == pytest.approx(40.0)


def test_springs_and_dampers_match_table_1(physics):
  stiffness = physics.named.model.jnt_stiffness
  damping = physics.named.model.dof_damping
  tendon_names = [physics.model.id2name(i, 'tendon') for i in range(physics.model.ntendon)]
  for leg in 'rl':
    assert stiffness[PREFIX + f'wobble_{leg}'] == 6000.0          # k1
    assert damping[PREFIX + f'wobble_{leg}'] == 300.0             # c1
    assert stiffness[PREFIX + f'contraction_{leg}'] == 10000.0    # k3
    assert damping[PREFIX + f'contraction_{leg}'] == 0.0
    coupling = tendon_names.index(PREFIX + f'wobble_coupling_{leg}')
    assert physics.model.tendon_stiffness[coupling] == 6000.0     # k2
    assert physics.model.tendon_damping[coupling] == 650.0        # c2
    assert stiffness[PREFIX + f'thigh_slide_{leg}'] == 0.0        # only the actuator drives h
  hip_r, hip_l = PREFIX + 'hip_r', PREFIX + 'hip_l'
  if PREFIX + 'hip_spring' in tendon_names:  # leg-to-leg option
    spring = tendon_names.index(PREFIX + 'hip_spring')
    assert physics.model.tendon_stiffness[spring] == 25.0
    assert physics.model.tendon_damping[spring] == 2.0
    assert stiffness[hip_r] == stiffness[hip_l] == 0.0
  else:
    assert stiffness[hip_r] == stiffness[hip_l] == 25.0             # k_hip
    assert damping[hip_r] == damping[hip_l] == 2.0                  # c_hip


def test_actuators_are_600_newton_linear_motors_on_the_thigh(physics):
  model = physics.model
  assert model.nu == 2
  for i, leg in enumerate('rl'):
    assert model.id2name(i, 'actuator') == PREFIX + f'push_{leg}'
    assert model.actuator_gear[i, 0] == 600.0
    np.testing.assert_array_equal(model.actuator_ctrlrange[i], [-1, 1])
    joint = model.actuator_trnid[i, 0]
    assert model.id2name(joint, 'joint') == PREFIX + f'thigh_slide_{leg}'
    assert model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_SLIDE


def test_feet_are_arcs_of_twenty_spheres_of_radius_l_over_3(physics):
  model = physics.model
  for leg in 'rl':
    foot = model.name2id(PREFIX + f'foot_{leg}', 'body')
    spheres = np.flatnonzero(model.geom_bodyid == foot)
    assert len(spheres) == 20
    assert np.all(model.geom_type[spheres] == mujoco.mjtGeom.mjGEOM_SPHERE)
    radius = model.geom_size[spheres, 0]
    np.testing.assert_allclose(radius, walker.FOOT_SPHERE_RADIUS)
    # Sphere surfaces lie on the arc of radius r about the foot frame's origin.
    reach = np.linalg.norm(model.geom_pos[spheres], axis=1) + radius
    np.testing.assert_allclose(reach, 0.8 / 3, atol=1e-5)
    # Sole at h = d = 0 is l = 0.8 m below the hip axis.
    sole = model.body_pos[foot][2] + model.body_pos[model.body_parentid[foot]][2] - reach[0]
    assert sole == pytest.approx(-0.8, abs=1e-4)


def test_only_feet_and_hip_collide(physics):
  model = physics.model
  colliding = {model.id2name(i, 'geom') for i in range(model.ngeom)
               if model.geom_contype[i] or model.geom_conaffinity[i]}
  walker_geoms = {name for name in colliding if name.startswith(PREFIX)}
  assert walker_geoms == {PREFIX + 'hip'} | {
      PREFIX + f'foot_{leg}_sphere_{i:02d}' for leg in 'rl' for i in range(20)}


def test_sagittal_plane_root_and_timesteps(physics):
  model = physics.model
  root = [model.id2name(i, 'joint') for i in range(3)]
  assert root == [PREFIX + 'root_x', PREFIX + 'root_z', PREFIX + 'root_pitch']
  np.testing.assert_array_equal(model.jnt_axis[:3], [[1, 0, 0], [0, 0, 1], [0, 1, 0]])
  assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
  assert model.opt.timestep == 0.001
  assert model.ncam >= 2


def test_standalone_xml_compiles_to_the_same_body():
  model = mujoco.MjModel.from_xml_path(walker.XML_PATH)
  assert model.body_mass.sum() == pytest.approx(40.0)
  assert model.ngeom == 1 + 2 * (2 + 20) and model.nu == 2  # hip; thigh, tibia, 20 spheres


def test_bad_hip_spring_is_rejected():
  with pytest.raises(ValueError, match='hip_spring'):
    walker.PassiveBiped(hip_spring='diagonal')


@pytest.mark.parametrize('hip_spring', ['leg_to_hip', 'leg_to_leg'])
def test_k_hip_and_c_hip_set_the_hip_springs_where_they_act(hip_spring):
  env = suite.load('passive_biped', 'walk',
                   task_kwargs=dict(hip_spring=hip_spring, k_hip=12.5, c_hip=0.5))
  model = env.physics.model
  hips = [model.name2id(PREFIX + f'hip_{leg}', 'joint') for leg in 'rl']
  if hip_spring == 'leg_to_leg':
    spring = model.name2id(PREFIX + 'hip_spring', 'tendon')
    assert (model.tendon_stiffness[spring], model.tendon_damping[spring]) == (12.5, 0.5)
    assert all(model.jnt_stiffness[j] == 0.0 for j in hips)
  else:
    assert all(model.jnt_stiffness[j] == 12.5 for j in hips)
    assert all(model.dof_damping[model.jnt_dofadr[j]] == 0.5 for j in hips)


@pytest.mark.parametrize('kwargs', [dict(k_hip=-1.0), dict(c_hip=float('nan'))])
def test_bad_hip_spring_values_raise(kwargs):
  with pytest.raises(ValueError, match='must be a finite number >= 0'):
    suite.load('passive_biped', 'walk', task_kwargs=kwargs)
