<!-- U-CAT in a test tank: floor, water volume (visual only), light. -->
<mujoco model="ucat scene">
  <include file="ucat.xml"/>

  <statistic center="0 0 0.8" extent="6"/>
  <visual>
    <headlight diffuse="0.5 0.5 0.5" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="120" elevation="-35"/>
    <rgba haze="0.15 0.3 0.4 1"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512"
             height="3072"/>
    <texture type="2d" name="tank_floor" builtin="checker" mark="edge" rgb1="0.55 0.6 0.6"
             rgb2="0.45 0.5 0.5" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="tank_floor" texture="tank_floor" texuniform="true" texrepeat="8 8"
              reflectance="0.05"/>
    <material name="water" rgba="0.1 0.45 0.7 0.12"/>
    <material name="wall" rgba="0.7 0.75 0.78 0.25"/>
  </asset>

  <worldbody>
    <light pos="0 0 6" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="6 6 0.05" material="tank_floor" contype="0"
          conaffinity="0"/>
    <!-- water: 12 m x 12 m x 2 m, no physics (hydrodynamics come from the plant code) -->
    <geom name="water" type="box" pos="0 0 1" size="6 6 1" material="water" contype="0"
          conaffinity="0" group="1"/>
    <geom name="wall_n" type="box" pos="0 6 1" size="6 0.02 1" material="wall" contype="0" conaffinity="0"/>
    <geom name="wall_s" type="box" pos="0 -6 1" size="6 0.02 1" material="wall" contype="0" conaffinity="0"/>
    <geom name="wall_e" type="box" pos="6 0 1" size="0.02 6 1" material="wall" contype="0" conaffinity="0"/>
    <geom name="wall_w" type="box" pos="-6 0 1" size="0.02 6 1" material="wall" contype="0" conaffinity="0"/>
  </worldbody>
</mujoco>
