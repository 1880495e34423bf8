<!-- The passive biped of Koseki, Kutsuzawa, Owaki and Hayashibe (2023), Table 1. Units: m, kg, s, N, rad.

Sagittal-plane model: the hip segment (root) slides in x and z and pitches about y (theta,
positive = leaning forward). Each leg hangs from a passive hip hinge (phi, positive = foot
forward) with a torsional spring k_hip and damper c_hip to the hip segment. A linear actuator
(|F| <= 600 N) slides the thigh along the leg axis (h, positive = leg extension). Below the thigh,
the wobbling-mass mechanism: the tibia mass slides on the thigh (w; k1, c1), the foot slides on
the thigh (leg contraction d, positive = shorter leg; k3) and is coupled to the tibia by a fixed
tendon on d - w (k2, c2). Each foot is an arc of radius r = l/3 made of 20 spheres spanning
90 degrees. At h = d = 0 the hip-to-sole distance is the leg length l = 0.8.
-->
<mujoco model="passive_biped">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.001" integrator="implicitfast"/>

  <default>
    <default class="passive_biped">
      <joint limited="true" armature="0"/>
      <geom contype="0" conaffinity="0" group="1" rgba="0.7 0.5 0.3 1"/>
      <default class="hip">
        <joint type="hinge" axis="0 -1 0" range="-1.2 1.2" stiffness="25" damping="2"/>
      </default>
      <default class="thigh_slide">
        <joint type="slide" axis="0 0 -1" range="-0.3 0.3"/>
      </default>
      <default class="wobble">
        <joint type="slide" axis="0 0 1" range="-0.15 0.15" stiffness="6000" damping="300"/>
      </default>
      <default class="contraction">
        <joint type="slide" axis="0 0 1" range="-0.05 0.15" stiffness="10000"/>
      </default>
      <default class="thigh">
        <geom type="capsule" size="0.03" rgba="0.8 0.6 0.4 1"/>
      </default>
      <default class="tibia">
        <geom type="capsule" size="0.04" rgba="0.4 0.4 0.7 1"/>
      </default>
      <default class="sole">
        <geom type="sphere" size="0.012" contype="2" conaffinity="1" group="0" condim="3"
              friction="1 0.005 0.0001" rgba="0.2 0.2 0.2 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="hip" childclass="passive_biped">
      <camera name="side" mode="trackcom" pos="0 -2.8 -0.2" xyaxes="1 0 0 0 0 1"/>
      <camera name="back" mode="trackcom" pos="-3.5 0 0.3" xyaxes="0 -1 0 0 0 1"/>
      <joint name="root_x" type="slide" axis="1 0 0" limited="false"/>
      <joint name="root_z" type="slide" axis="0 0 1" limited="false"/>
      <joint name="root_pitch" type="hinge" axis="0 1 0" limited="false"/>
      <inertial pos="0 0 0" mass="20" diaginertia="0.167 0.083 0.217"/>
      <geom name="hip" type="box" size="0.1 0.15 0.05" contype="2" conaffinity="1" group="0"
            rgba="0.5 0.5 0.5 1"/>
    <body name="thigh_r" pos="0 -0.12 0">
      <joint name="hip_r" class="hip"/>
      <joint name="thigh_slide_r" class="thigh_slide"/>
      <inertial pos="0 0 -0.2" mass="6" diaginertia="0.08 0.08 0.003"/>
      <geom name="thigh_r" class="thigh" fromto="0 0 0.3 0 0 -0.4"/>
      <body name="tibia_r" pos="0 0 -0.45">
        <joint name="wobble_r" class="wobble"/>
        <inertial pos="0 0 0" mass="3" diaginertia="0.01 0.01 0.001"/>
        <geom name="tibia_r" class="tibia" fromto="0 0 0.1 0 0 -0.1"/>
      </body>
      <body name="foot_r" pos="0 0 -0.53333">
        <joint name="contraction_r" class="contraction"/>
        <inertial pos="0 0 -0.24008" mass="1" diaginertia="0.006 0.006 0.001"/>
        <site name="sole_r" pos="0 0 -0.26667" size="0.01"/>
          <geom name="foot_r_sphere_00" class="sole" pos="-0.18008 0 -0.18008"/>
          <geom name="foot_r_sphere_01" class="sole" pos="-0.16459 0 -0.19433"/>
          <geom name="foot_r_sphere_02" class="sole" pos="-0.14798 0 -0.20726"/>
          <geom name="foot_r_sphere_03" class="sole" pos="-0.13036 0 -0.21877"/>
          <geom name="foot_r_sphere_04" class="sole" pos="-0.11185 0 -0.22879"/>
          <geom name="foot_r_sphere_05" class="sole" pos="-0.09257 0 -0.23725"/>
          <geom name="foot_r_sphere_06" class="sole" pos="-0.07267 0 -0.24408"/>
          <geom name="foot_r_sphere_07" class="sole" pos="-0.05226 0 -0.24925"/>
          <geom name="foot_r_sphere_08" class="sole" pos="-0.03150 0 -0.25271"/>
          <geom name="foot_r_sphere_09" class="sole" pos="-0.01052 0 -0.25445"/>
          <geom name="foot_r_sphere_10" class="sole" pos="0.01052 0 -0.25445"/>
          <geom name="foot_r_sphere_11" class="sole" pos="0.03150 0 -0.25271"/>
          <geom name="foot_r_sphere_12" class="sole" pos="0.05226 0 -0.24925"/>
          <geom name="foot_r_sphere_13" class="sole" pos="0.07267 0 -0.24408"/>
          <geom name="foot_r_sphere_14" class="sole" pos="0.09257 0 -0.23725"/>
          <geom name="foot_r_sphere_15" class="sole" pos="0.11185 0 -0.22879"/>
          <geom name="foot_r_sphere_16" class="sole" pos="0.13036 0 -0.21877"/>
          <geom name="foot_r_sphere_17" class="sole" pos="0.14798 0 -0.20726"/>
          <geom name="foot_r_sphere_18" class="sole" pos="0.16459 0 -0.19433"/>
          <geom name="foot_r_sphere_19" class="sole" pos="0.18008 0 -0.18008"/>
      </body>
    </body>
    <body name="thigh_l" pos="0 0.12 0">
      <joint name="hip_l" class="hip"/>
      <joint name="thigh_slide_l" class="thigh_slide"/>
      <inertial pos="0 0 -0.2" mass="6" diaginertia="0.08 0.08 0.003"/>
      <geom name="thigh_l" class="thigh" fromto="0 0 0.3 0 0 -0.4"/>
      <body name="tibia_l" pos="0 0 -0.45">
        <joint name="wobble_l" class="wobble"/>
        <inertial pos="0 0 0" mass="3" diaginertia="0.01 0.01 0.001"/>
        <geom name="tibia_l" class="tibia" fromto="0 0 0.1 0 0 -0.1"/>
      </body>
      <body name="foot_l" pos="0 0 -0.53333">
        <joint name="contraction_l" class="contraction"/>
        <inertial pos="0 0 -0.24008" mass="1" diaginertia="0.006 0.006 0.001"/>
        <site name="sole_l" pos="0 0 -0.26667" size="0.01"/>
          <geom name="foot_l_sphere_00" class="sole" pos="-0.18008 0 -0.18008"/>
          <geom name="foot_l_sphere_01" class="sole" pos="-0.16459 0 -0.19433"/>
          <geom name="foot_l_sphere_02" class="sole" pos="-0.14798 0 -0.20726"/>
          <geom name="foot_l_sphere_03" class="sole" pos="-0.13036 0 -0.21877"/>
          <geom name="foot_l_sphere_04" class="sole" pos="-0.11185 0 -0.22879"/>
          <geom name="foot_l_sphere_05" class="sole" pos="-0.09257 0 -0.23725"/>
          <geom name="foot_l_sphere_06" class="sole" pos="-0.07267 0 -0.24408"/>
          <geom name="foot_l_sphere_07" class="sole" pos="-0.05226 0 -0.24925"/>
          <geom name="foot_l_sphere_08" class="sole" pos="-0.03150 0 -0.25271"/>
          <geom name="foot_l_sphere_09" class="sole" pos="-0.01052 0 -0.25445"/>
          <geom name="foot_l_sphere_10" class="sole" pos="0.01052 0 -0.25445"/>
          <geom name="foot_l_sphere_11" class="sole" pos="0.03150 0 -0.25271"/>
          <geom name="foot_l_sphere_12" class="sole" pos="0.05226 0 -0.24925"/>
          <geom name="foot_l_sphere_13" class="sole" pos="0.07267 0 -0.24408"/>
          <geom name="foot_l_sphere_14" class="sole" pos="0.09257 0 -0.23725"/>
          <geom name="foot_l_sphere_15" class="sole" pos="0.11185 0 -0.22879"/>
          <geom name="foot_l_sphere_16" class="sole" pos="0.13036 0 -0.21877"/>
          <geom name="foot_l_sphere_17" class="sole" pos="0.14798 0 -0.20726"/>
          <geom name="foot_l_sphere_18" class="sole" pos="0.16459 0 -0.19433"/>
          <geom name="foot_l_sphere_19" class="sole" pos="0.18008 0 -0.18008"/>
      </body>
    </body>
    </body>
  </worldbody>

  <tendon>
    <fixed name="wobble_coupling_r" stiffness="6000" damping="650" springlength="0 0">
      <joint joint="contraction_r" coef="1"/>
      <joint joint="wobble_r" coef="-1"/>
    </fixed>
    <fixed name="wobble_coupling_l" stiffness="6000" damping="650" springlength="0 0">
      <joint joint="contraction_l" coef="1"/>
      <joint joint="wobble_l" coef="-1"/>
    </fixed>
  </tendon>

  <actuator>
    <motor name="push_r" joint="thigh_slide_r" gear="600" ctrlrange="-1 1" ctrllimited="true"/>
    <motor name="push_l" joint="thigh_slide_l" gear="600" ctrlrange="-1 1" ctrllimited="true"/>
  </actuator>

  <sensor>
    <actuatorfrc name="push_r_force" actuator="push_r"/>
    <actuatorfrc name="push_l_force" actuator="push_l"/>
  </sensor>
</mujoco>
