<!-- Active magnetic bearing (AMB), one radial axis, of Kaldmae & Kotta (2020), Sec. 4.2,
     eq. (24), Table 3. Rigid rotor only: the electromagnets (flux states x3, x4 and the
     force m theta1 x3 x4) are a side model in mjdob.plants.amb that writes the magnetic
     force into qfrc_applied of joint x1 every physics step. Provenance of every number:
     README.md in this folder. Lengths in m, masses in kg. -->
<mujoco model="amb">
  <compiler angle="radian" autolimits="true"/>
  <!-- gravity (default -z) acts along the rotor axis, which has no joint: the radial axis
       x1 carries none, as eq. (24) assumes. The plant sets timestep = dt_physics. -->
  <option timestep="1e-5" integrator="Euler"/>

  <default>
    <default class="amb">
      <joint damping="0" armature="0" frictionloss="0"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="stator" rgba="0.55 0.57 0.6 1" specular="0.5" shininess="0.6"/>
    <material name="coil_active" rgba="0.78 0.45 0.2 1" specular="0.6" shininess="0.7"/>
    <material name="coil_idle" rgba="0.5 0.36 0.25 1" specular="0.3" shininess="0.3"/>
    <material name="rotor" rgba="0.3 0.32 0.36 1" specular="0.6" shininess="0.7"/>
    <material name="shaft" rgba="0.8 0.82 0.85 1" specular="0.9" shininess="0.9"/>
    <material name="bronze" rgba="0.72 0.55 0.25 1" specular="0.5" shininess="0.5"/>
    <material name="marker" rgba="0.85 0.1 0.1 1"/>
    <material name="frame" rgba="0.25 0.27 0.3 1"/>
  </asset>

  <worldbody>
    <!-- stator (fixed): laminated yoke ring, four pole shoes with coils at +x, +y, -x, -y.
         Only the +x / -x pair (bright copper) is modelled: magnet 1 at +x (air gap
         s0 - x1), magnet 2 at -x (air gap s0 + x1). Inner pole radius 0.0504 m = rotor
         radius 0.05 m + s0. -->
    <body name="stator" pos="0 0 0" childclass="amb">
      <geom name="yoke_0" class="visual" type="box" size="0.0100 0.0114 0.0250" pos="0.0843 0.0111 0.3000" euler="0 0 0.1309" material="stator"/>
      <geom name="yoke_1" class="visual" type="box" size="0.0100 0.0114 0.0250" pos="0.0785 0.0325 0.3000" euler="0 0 0.3927" material="stator"/>
      <geom name="yoke_2" class="visual" type="box" size="0.0100 0.0114 0.0250" pos="0.0674 0.0517 0.3000" euler="0 0 0.6545" material="stator"/>
      <geom name="yoke_3" class="visual" type="box" size="0.0100 0.0114 0.0250" pos="0.0517 0.0674 0.3000" euler="0 0 0.9163" material="stator"/>
      <geom name="yoke_4" class="visual" type="box" size="0.0100 0.0114 0.0250" pos="0.0325 0.0785 0.3000" euler="0 0 1.1781" material="stator"/>
      <geom name="yoke_5" class="visual" type="box" size="0.0100 0.0114 0.0250" pos="0.0111 0.0843 0.3000" euler="0 0 1.4399" material="stator"/>
      <geom name="yoke_6" class="visual" type="box" size="0.0100 0.0114 0.0250" pos="-0.0111 0.0843 0.3000" euler="0 0 1.7017" material="stator"/>
      <geom name="yoke_7" class="visual" type="box" size="0.0100 0.0114 0.0250" pos="-0.0325 0.0785 0.3000" euler="0 0 1.9635" material="stator"/>
      <geom name="yoke_8" class="visual" type="box" size="0.0100 0.0114 0.0250" pos="-0.0517 0.0674 0.3000" euler="0 0 2.2253" material="stator"/>
      <geom name="yoke_9" class="visual" type="box" size="0.0100 0.0114 0.0250" pos="-0.0674 0.0517 0.3000" euler="0 0 2.4871" material="stator"/>
      <geom name="yoke_10" class="visual" type="box" size="0.0100 0.0114 0.0250" pos="-0.0785 0.0325 0.3000" euler="0 0 2.7489" material="stator"/>
      <geom name="yoke_11" class="visual" type="box" size="0.0100 0.0114 0.0250" pos="-0.0843 0.0111 0.3000" euler="0 0 3.0107" material="stator"/>
      <geom name="yoke_12" class="visual" type="box" size="0.0100 0.0114 0.0250" pos="-0.0843 -0.0111 0.3000" euler="0 0 3.2725" material="stator"/>
      <geom name="yoke_13" class="visual" type="box" size="0.0100 0.0114 0.0250" pos="-0.0785 -0.0325 0.3000" euler="0 0 3.5343" material="stator"/>
      <geom name="yoke_14" class="visual" type="box" size="0.0100 0.0114 0.0250" pos="-0.0674 -0.0517 0.3000" euler="0 0 3.7961" material="stator"/>
      <geom name="yoke_15" class="visual" type="box" size="0.0100 0.0114 0.0250" pos="-0.0517 -0.0674 0.3000" euler="0 0 4.0579" material="stator"/>
      <geom name="yoke_16" class="visual" type="box" size="0.0100 0.0114 0.0250" pos="-0.0325 -0.0785 0.3000" euler="0 0 4.3197" material="stator"/>
      <geom name="yoke_17" class="visual" type="box" size="0.0100 0.0114 0.0250" pos="-0.0111 -0.0843 0.3000" euler="0 0 4.5815" material="stator"/>
      <geom name="yoke_18" class="visual" type="box" size="0.0100 0.0114 0.0250" pos="0.0111 -0.0843 0.3000" euler="0 0 4.8433" material="stator"/>
      <geom name="yoke_19" class="visual" type="box" size="0.0100 0.0114 0.0250" pos="0.0325 -0.0785 0.3000" euler="0 0 5.1051" material="stator"/>
      <geom name="yoke_20" class="visual" type="box" size="0.0100 0.0114 0.0250" pos="0.0517 -0.0674 0.3000" euler="0 0 5.3669" material="stator"/>
      <geom name="yoke_21" class="visual" type="box" size="0.0100 0.0114 0.0250" pos="0.0674 -0.0517 0.3000" euler="0 0 5.6287" material="stator"/>
      <geom name="yoke_22" class="visual" type="box" size="0.0100 0.0114 0.0250" pos="0.0785 -0.0325 0.3000" euler="0 0 5.8905" material="stator"/>
      <geom name="yoke_23" class="visual" type="box" size="0.0100 0.0114 0.0250" pos="0.0843 -0.0111 0.3000" euler="0 0 6.1523" material="stator"/>
      <geom name="pole_pos_x" class="visual" type="box" size="0.0124 0.014 0.022" pos="0.0628 0.0000 0.3" euler="0 0 0.0000" material="stator"/>
      <geom name="pole_pos_x_coil" class="visual" type="box" size="0.008 0.02 0.026" pos="0.0660 0.0000 0.3" euler="0 0 0.0000" material="coil_active"/>
      <geom name="pole_pos_y" class="visual" type="box" size="0.0124 0.014 0.022" pos="0.0000 0.0628 0.3" euler="0 0 1.5708" material="stator"/>
      <geom name="pole_pos_y_coil" class="visual" type="box" size="0.008 0.02 0.026" pos="0.0000 0.0660 0.3" euler="0 0 1.5708" material="coil_idle"/>
      <geom name="pole_neg_x" class="visual" type="box" size="0.0124 0.014 0.022" pos="-0.0628 0.0000 0.3" euler="0 0 3.1416" material="stator"/>
      <geom name="pole_neg_x_coil" class="visual" type="box" size="0.008 0.02 0.026" pos="-0.0660 0.0000 0.3" euler="0 0 3.1416" material="coil_active"/>
      <geom name="pole_neg_y" class="visual" type="box" size="0.0124 0.014 0.022" pos="-0.0000 -0.0628 0.3" euler="0 0 4.7124" material="stator"/>
      <geom name="pole_neg_y_coil" class="visual" type="box" size="0.008 0.02 0.026" pos="-0.0000 -0.0660 0.3" euler="0 0 4.7124" material="coil_idle"/>
      <!-- touchdown (backup) bearings: bronze bushes around the shaft at z = 0.1 and 0.5 m,
           radial clearance 0.2 mm (drawn larger; the physical limit is the range of joint x1) -->
      <geom name="touchdown_low_0" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="0.0192 0.0038 0.1000" euler="0 0 0.1963" material="bronze"/>
      <geom name="touchdown_low_1" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="0.0163 0.0109 0.1000" euler="0 0 0.5890" material="bronze"/>
      <geom name="touchdown_low_2" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="0.0109 0.0163 0.1000" euler="0 0 0.9817" material="bronze"/>
      <geom name="touchdown_low_3" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="0.0038 0.0192 0.1000" euler="0 0 1.3744" material="bronze"/>
      <geom name="touchdown_low_4" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="-0.0038 0.0192 0.1000" euler="0 0 1.7671" material="bronze"/>
      <geom name="touchdown_low_5" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="-0.0109 0.0163 0.1000" euler="0 0 2.1598" material="bronze"/>
      <geom name="touchdown_low_6" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="-0.0163 0.0109 0.1000" euler="0 0 2.5525" material="bronze"/>
      <geom name="touchdown_low_7" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="-0.0192 0.0038 0.1000" euler="0 0 2.9452" material="bronze"/>
      <geom name="touchdown_low_8" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="-0.0192 -0.0038 0.1000" euler="0 0 3.3379" material="bronze"/>
      <geom name="touchdown_low_9" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="-0.0163 -0.0109 0.1000" euler="0 0 3.7306" material="bronze"/>
      <geom name="touchdown_low_10" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="-0.0109 -0.0163 0.1000" euler="0 0 4.1233" material="bronze"/>
      <geom name="touchdown_low_11" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="-0.0038 -0.0192 0.1000" euler="0 0 4.5160" material="bronze"/>
      <geom name="touchdown_low_12" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="0.0038 -0.0192 0.1000" euler="0 0 4.9087" material="bronze"/>
      <geom name="touchdown_low_13" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="0.0109 -0.0163 0.1000" euler="0 0 5.3014" material="bronze"/>
      <geom name="touchdown_low_14" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="0.0163 -0.0109 0.1000" euler="0 0 5.6941" material="bronze"/>
      <geom name="touchdown_low_15" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="0.0192 -0.0038 0.1000" euler="0 0 6.0868" material="bronze"/>
      <geom name="touchdown_high_0" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="0.0192 0.0038 0.5000" euler="0 0 0.1963" material="bronze"/>
      <geom name="touchdown_high_1" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="0.0163 0.0109 0.5000" euler="0 0 0.5890" material="bronze"/>
      <geom name="touchdown_high_2" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="0.0109 0.0163 0.5000" euler="0 0 0.9817" material="bronze"/>
      <geom name="touchdown_high_3" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="0.0038 0.0192 0.5000" euler="0 0 1.3744" material="bronze"/>
      <geom name="touchdown_high_4" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="-0.0038 0.0192 0.5000" euler="0 0 1.7671" material="bronze"/>
      <geom name="touchdown_high_5" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="-0.0109 0.0163 0.5000" euler="0 0 2.1598" material="bronze"/>
      <geom name="touchdown_high_6" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="-0.0163 0.0109 0.5000" euler="0 0 2.5525" material="bronze"/>
      <geom name="touchdown_high_7" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="-0.0192 0.0038 0.5000" euler="0 0 2.9452" material="bronze"/>
      <geom name="touchdown_high_8" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="-0.0192 -0.0038 0.5000" euler="0 0 3.3379" material="bronze"/>
      <geom name="touchdown_high_9" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="-0.0163 -0.0109 0.5000" euler="0 0 3.7306" material="bronze"/>
      <geom name="touchdown_high_10" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="-0.0109 -0.0163 0.5000" euler="0 0 4.1233" material="bronze"/>
      <geom name="touchdown_high_11" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="-0.0038 -0.0192 0.5000" euler="0 0 4.5160" material="bronze"/>
      <geom name="touchdown_high_12" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="0.0038 -0.0192 0.5000" euler="0 0 4.9087" material="bronze"/>
      <geom name="touchdown_high_13" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="0.0109 -0.0163 0.5000" euler="0 0 5.3014" material="bronze"/>
      <geom name="touchdown_high_14" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="0.0163 -0.0109 0.5000" euler="0 0 5.6941" material="bronze"/>
      <geom name="touchdown_high_15" class="visual" type="box" size="0.0044 0.0040 0.0080" pos="0.0192 -0.0038 0.5000" euler="0 0 6.0868" material="bronze"/>
      <geom name="frame_low" class="visual" type="cylinder" size="0.11 0.005" pos="0 0 0.005"
            material="frame"/>
      <geom name="post_a" class="visual" type="box" size="0.008 0.02 0.25" pos="-0.0742 0.0742 0.25" euler="0 0 -0.7854" material="frame"/>
      <geom name="post_b" class="visual" type="box" size="0.008 0.02 0.25" pos="-0.0742 -0.0742 0.25" euler="0 0 0.7854" material="frame"/>
    </body>

    <!-- rotor: laminated disc in the bearing plane z = 0.3 m on a 0.6 m shaft. Radial slide
         x1 (world x) first, then the spin hinge about the shaft axis through the geometric
         centre, so qpos = (x1, spin angle). -->
    <body name="rotor" pos="0 0 0.3" childclass="amb">
      <!-- touchdown bearings: hard limit |x1| <= 0.2 mm = half the 0.4 mm air gap. The limit
           is a stiff constraint (time constant 1e-4 s, critically damped), like the
           elastic bronze bush of a real backup bearing. -->
      <joint name="x1" type="slide" axis="1 0 0" range="-0.0002 0.0002"
             solreflimit="1e-4 1" solimplimit="0.99 0.999 1e-5"/>
      <joint name="spin" type="hinge" axis="0 0 1"/>
      <!-- m = 2.5 kg (Table 3), on the shaft axis; the plant rewrites it as m - m_u when a
           mass unbalance m_u is set (total stays m). Tilt inertia does not matter (no tilt
           joint); Iz = m r^2 / 2 for r = 0.05 m. -->
      <inertial pos="0 0 0" mass="2.5" diaginertia="0.02 0.02 0.003125"/>
      <geom name="rotor" class="visual" type="cylinder" size="0.05 0.022" material="rotor"/>
      <geom name="shaft" class="visual" type="cylinder" size="0.015 0.3" pos="0 0 0" material="shaft"/>
      <geom name="marker" class="visual" type="box" size="0.012 0.004 0.0222" pos="0.04 0 0"
            material="marker"/>
      <site name="centre" pos="0 0 0" size="0.005" group="4"/>
      <!-- mass unbalance: point mass m_u at radius e in the bearing plane, spinning with the
           rotor. Mass 0 by default; the plant sets mass and radius from AMBParams. -->
      <body name="unbalance" pos="0.045 0 0.024">
        <inertial pos="0 0 0" mass="0" diaginertia="0 0 0"/>
        <geom name="unbalance" class="visual" type="sphere" size="0.005" material="marker"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- spin drive: velocity servo holding the spin rate (ctrl in rad/s); gain 0.3 N m s
         gives a 10 ms time constant with Iz = 3.1e-3 kg m^2 -->
    <velocity name="spin_drive" joint="spin" kv="0.3"/>
  </actuator>

  <sensor>
    <jointpos name="x1" joint="x1"/>
    <jointvel name="x2" joint="x1"/>
    <jointpos name="spin" joint="spin"/>
    <jointvel name="spin_rate" joint="spin"/>
  </sensor>

  <keyframe>
    <!-- the paper's start: x1 = 100 um, at rest, not spinning -->
    <key name="home" qpos="0.0001 0" qvel="0 0"/>
  </keyframe>
</mujoco>
