<!-- The arm on a floor under a light, with a top-down camera; obstacles come per scenario. -->
<mujoco model="planar2r scene">
  <include file="planar2r.xml"/>
  <statistic center="0 0.25 0" extent="0.6"/>
  <visual>
    <!-- Cheap enough for Mesa's CPU renderer: no shadows, no multisampling. -->
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="0" offsamples="0"/>
    <rgba haze="1 1 1 1"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.92 0.92 0.92" rgb2="0.85 0.85 0.85"
             width="300" height="300"/>
    <material name="floor" texture="grid" texrepeat="10 10"/>
  </asset>
  <worldbody>
    <light name="top" pos="0 0.25 1.5" dir="0 0 -1" directional="true" castshadow="false"/>
    <geom name="floor" type="plane" size="1 1 0.01" pos="0 0.25 -0.02" material="floor"
          contype="0" conaffinity="0"/>
    <!-- Orthographic top view of the paper's workspace, x in [-0.5, 0.5], y in [0, 0.5] m;
         fovy is the visible height [m] for an orthographic camera. -->
    <camera name="top" pos="0 0.25 1.0" xyaxes="1 0 0 0 1 0" projection="orthographic" fovy="0.8"/>
  </worldbody>
</mujoco>
