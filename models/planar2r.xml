<!-- planar2r: the paper's 2R planar arm, links 0.30 m and 0.20 m, joints about z. The robot
     only; scene.xml adds floor and light, obstacles come per scenario through MjSpec.
     Where each number comes from: models/README.md. The links' masses and inertias, the
     joints' rotor inertia (armature) and friction, and the servos' gains and limits come from
     the hardware record hw/steppers.toml: harness.sim.model.build_model sets them from there,
     and a test keeps the values below equal to the shipped record's for a standalone load. -->
<mujoco model="planar2r">
  <compiler angle="radian" autolimits="true"/>
  <option integrator="implicitfast" timestep="0.001" gravity="0 0 -9.81"/>

  <default>
    <default class="planar2r">
      <joint axis="0 0 1" damping="0.05"/>
      <general gaintype="fixed" biastype="affine"/>
      <default class="visual">
        <geom type="capsule" contype="0" conaffinity="0" group="2" material="link"/>
      </default>
      <default class="collision">
        <!-- contype 2 / conaffinity 1: links collide with obstacles (contype 1 / conaffinity 2)
             and with nothing else, not each other, the base or the floor. -->
        <geom type="capsule" contype="2" conaffinity="1" group="3"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="link" rgba="0.85 0.55 0.15 1"/>
    <material name="base" rgba="0.3 0.3 0.3 1"/>
  </asset>

  <worldbody>
    <body name="base" childclass="planar2r">
      <geom name="base" type="cylinder" size="0.03 0.01" pos="0 0 -0.01" contype="0"
            conaffinity="0" material="base"/>
      <body name="link1">
        <joint name="shoulder" range="0 3.141592653589793" armature="3e-05"/>
        <inertial pos="0.27 0 0" mass="0.5" diaginertia="0.000078 0.0026 0.0026"/>
        <geom name="link1_visual" class="visual" fromto="0 0 0 0.3 0 0" size="0.01"/>
        <geom name="link1" class="collision" fromto="0 0 0 0.3 0 0" size="0.01"/>
        <body name="link2" pos="0.3 0 0">
          <joint name="elbow" range="-2.4188584057763776 2.4188584057763776" armature="8.2e-06"/>
          <inertial pos="0.1 0 0" mass="0.2" diaginertia="0.00003 0.0007 0.0007"/>
          <geom name="link2_visual" class="visual" fromto="0 0 0 0.2 0 0" size="0.01"/>
          <geom name="link2" class="collision" fromto="0 0 0 0.2 0 0" size="0.01"/>
          <site name="tool" pos="0.2 0 0" size="0.005"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- Position servos standing in for stepper motors: stiffness = holding torque x 50 rotor
         teeth, damping about critical, force limited to the holding torque (models/README.md). -->
    <general name="shoulder" joint="shoulder" class="planar2r" gainprm="63"
             biasprm="0 -63 -4.2530647773" forcerange="-1.26 1.26"/>
    <general name="elbow" joint="elbow" class="planar2r" gainprm="29.5"
             biasprm="0 -29.5 -0.5653031045" forcerange="-0.59 0.59"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="1.5707963267948966 -1.5707963267948966"
         ctrl="1.5707963267948966 -1.5707963267948966"/>
  </keyframe>
</mujoco>
