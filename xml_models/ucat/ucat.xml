<!-- U-CAT biomimetic underwater robot (Salumae et al.), planar SLOW-mode model of
     Kaldmae & Kotta (2020), eq. (28). Rigid body only: the hydrodynamics (added mass and
     its Coriolis/Munk terms, quadratic damping) are applied by mjdob.plants.ucat through
     qfrc_applied; MuJoCo's fluid model is NOT used (it has no acceleration-proportional
     added-mass force). Provenance of every number: README.md in this folder. -->
<mujoco model="ucat">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="Euler"/>

  <default>
    <default class="ucat">
      <joint damping="0" armature="0" frictionloss="0" limited="false"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="fin">
        <geom type="ellipsoid" size="0.11 0.06 0.006" rgba="0.12 0.12 0.14 1" contype="0"
              conaffinity="0" group="2" density="0"/>
      </default>
    </default>
  </default>

  <asset>
    <!-- hull colour, documented in README.md: rgba 1.0 0.78 0.05 1 (#FFC70D, "U-CAT yellow") -->
    <material name="hull" rgba="1.0 0.78 0.05 1" specular="0.4" shininess="0.5"/>
    <material name="dome" rgba="0.15 0.35 0.55 0.8" specular="0.8" shininess="0.9"/>
  </asset>

  <worldbody>
    <!-- hull centre of mass = origin of the planar joints; depth 1 m above the tank floor -->
    <body name="hull" pos="0 0 1.0" childclass="ucat">
      <!-- world-frame slide X, slide Y, hinge yaw: qpos = (X, Y, psi) = (x1, x3, x5) of eq. (28) -->
      <joint name="X" type="slide" axis="1 0 0"/>
      <joint name="Y" type="slide" axis="0 1 0"/>
      <joint name="psi" type="hinge" axis="0 0 1"/>
      <!-- rigid-body mass 19 kg, yaw inertia 0.5115 kg m^2 (README); roll/pitch values do
           not matter (those motions are not modelled) -->
      <inertial pos="0 0 0" mass="19" diaginertia="0.25 0.35 0.5115"/>
      <geom name="hull" class="visual" type="ellipsoid" size="0.24 0.17 0.12" material="hull"/>
      <geom name="dome" class="visual" type="ellipsoid" size="0.07 0.06 0.03" pos="0.17 0 0.06"
            material="dome"/>
      <geom name="camera" class="visual" type="sphere" size="0.035" pos="0.235 0 0"
            rgba="0.05 0.05 0.05 1"/>
      <!-- four flapping fins (visual only: their thrust is the inputs u1..u3) -->
      <geom name="fin_front_left" class="fin" pos="0.12 0.21 0" euler="0 0 0.35"/>
      <geom name="fin_front_right" class="fin" pos="0.12 -0.21 0" euler="0 0 -0.35"/>
      <geom name="fin_rear_left" class="fin" pos="-0.12 0.21 0" euler="0 0 -0.35"/>
      <geom name="fin_rear_right" class="fin" pos="-0.12 -0.21 0" euler="0 0 0.35"/>
      <!-- where thrust acts (body frame, at the centre of mass) -->
      <site name="thrust" pos="0 0 0" size="0.01" group="4"/>
      <!-- where the disturbance wrench enters (xfrc_applied on body 'hull', world frame, at COM) -->
      <site name="disturbance" pos="0 0 0" size="0.01" group="4"/>
    </body>
  </worldbody>

  <actuator>
    <!-- u1 surge force, u2 sway force (N), u3 yaw moment (N m), all in the body frame -->
    <motor name="u1" site="thrust" gear="1 0 0 0 0 0" ctrllimited="false"/>
    <motor name="u2" site="thrust" gear="0 1 0 0 0 0" ctrllimited="false"/>
    <motor name="u3" site="thrust" gear="0 0 0 0 0 1" ctrllimited="false"/>
  </actuator>

  <sensor>
    <jointpos name="X" joint="X"/>
    <jointpos name="Y" joint="Y"/>
    <jointpos name="psi" joint="psi"/>
    <!-- body-frame linear velocity (u, v, .) and angular velocity (., ., r) at the COM -->
    <velocimeter name="body_vel" site="thrust"/>
    <gyro name="body_gyro" site="thrust"/>
  </sensor>

  <keyframe>
    <!-- the paper's start: (X, Y) = (-4, 4) m, psi = 0, at rest -->
    <key name="home" qpos="-4 4 0" qvel="0 0 0"/>
  </keyframe>
</mujoco>
