<!-- Active magnetic bearing on a test stand: floor, light, a camera on the bearing plane. -->
<mujoco model="amb scene">
  <include file="amb.xml"/>

  <statistic center="0 0 0.3" extent="0.5"/>
  <visual>
    <headlight diffuse="0.5 0.5 0.5" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="135" elevation="-30"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.4 0.45 0.5" rgb2="0 0 0" width="512"
             height="3072"/>
    <texture type="2d" name="floor" builtin="checker" mark="edge" rgb1="0.35 0.37 0.4"
             rgb2="0.3 0.32 0.35" markrgb="0.6 0.6 0.6" width="300" height="300"/>
    <material name="floor" texture="floor" texuniform="true" texrepeat="8 8" reflectance="0.1"/>
  </asset>

  <worldbody>
    <light pos="0.5 0.5 1.5" dir="-0.3 -0.3 -1" directional="true"/>
    <geom name="floor" type="plane" size="1 1 0.05" material="floor" contype="0" conaffinity="0"/>
    <camera name="bearing" pos="0.55 -0.55 0.6" xyaxes="0.707 0.707 0 -0.3 0.3 0.9"/>
  </worldbody>
</mujoco>
