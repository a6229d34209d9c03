<!-- The arm on a floor under a light, with a top-down camera; obstacles come per scenario. -->
<mujoco model="planar2r scene">
  <include file="planar2r.xml"/>
  <statistic center="0 0.25 0" extent="0.6"/>
  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.92 0.92 0.92" rgb2="0.85 0.85 0.85"
             width="300" height="300"/>
    <material name="floor" texture="grid" texrepeat="10 10"/>
  </asset>
  <worldbody>
    <light name="top" pos="0 0.25 1.5" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0.6 0.6 0.01" pos="0 0.25 -0.02" material="floor"
          contype="0" conaffinity="0"/>
    <camera name="top" pos="0 0.25 1.2" xyaxes="1 0 0 0 1 0" fovy="45"/>
  </worldbody>
</mujoco>
