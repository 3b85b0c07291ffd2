<!--
  Hopper: planar one-legged robot, equivalent to Gymnasium Hopper-v4
  (MuJoCo 2.2.2). Written in local coordinates; all capsules use fromto in
  the body frame, so the compiled geoms, masses and inertias match the
  original global-coordinate file.

  Dynamics: RK4, dt 0.002, Newton, 100 iterations (env uses frame_skip 4).
  Visual elements (textures, materials, lights, camera) carry no mass and
  do not collide, so they do not change the dynamics.
-->
<mujoco model="hopper">
  <compiler angle="degree" coordinate="local" inertiafromgeom="true"/>

  <option timestep="0.002" integrator="RK4" solver="Newton" iterations="100"
          tolerance="1e-8" gravity="0 0 -9.81"/>

  <default>
    <!-- 2.2.2 has autolimits off: limits must be switched on explicitly -->
    <joint limited="true" armature="1" damping="1"/>
    <geom contype="1" conaffinity="1" condim="1" margin="0.001"
          solref="0.02 1" solimp="0.8 0.8 0.01" material="body_mat"/>
    <motor ctrllimited="true" ctrlrange="-0.4 0.4"/>
  </default>

  <visual>
    <map znear="0.02"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.4 0.4 0.4" specular="0 0 0"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.45 0.6 0.8"
             rgb2="0.05 0.05 0.1" width="256" height="256"/>
    <texture name="checker" type="2d" builtin="checker" rgb1="0.2 0.3 0.4"
             rgb2="0.1 0.15 0.2" width="256" height="256" mark="edge"
             markrgb="0.4 0.45 0.5"/>
    <material name="floor_mat" texture="checker" texrepeat="40 40"
              texuniform="false" reflectance="0.2"/>
    <material name="body_mat" rgba="0.8 0.6 0.4 1" specular="0.3" shininess="0.5"/>
  </asset>

  <worldbody>
    <light name="sun" directional="true" pos="0 0 5" dir="0 0 -1"
           diffuse="0.6 0.6 0.6" specular="0.1 0.1 0.1" castshadow="false"/>
    <!-- plane: contype/conaffinity 1 and margin/solimp come from the default -->
    <geom name="floor" type="plane" pos="0 0 0" size="20 20 0.125" condim="3"
          material="floor_mat"/>

    <body name="torso" pos="0 0 1.25">
      <light name="spot" mode="trackcom" pos="0 -2 3" dir="0 0.5 -1"
             diffuse="0.7 0.7 0.7" specular="0.2 0.2 0.2" cutoff="60"
             exponent="2"/>
      <camera name="track" mode="trackcom" pos="0 -3 -0.25" xyaxes="1 0 0 0 0 1"/>

      <!-- planar root: x slide, z slide (qpos0 = 1.25 via ref), pitch hinge -->
      <joint name="rootx" type="slide" axis="1 0 0" pos="0 0 -1.25"
             limited="false" armature="0" damping="0" stiffness="0"/>
      <joint name="rootz" type="slide" axis="0 0 1" pos="0 0 -1.25" ref="1.25"
             limited="false" armature="0" damping="0" stiffness="0"/>
      <joint name="rooty" type="hinge" axis="0 1 0" pos="0 0 0"
             limited="false" armature="0" damping="0" stiffness="0"/>
      <geom name="torso_geom" type="capsule" fromto="0 0 0.2 0 0 -0.2"
            size="0.05" friction="0.9"/>

      <body name="thigh" pos="0 0 -0.2">
        <joint name="thigh_joint" type="hinge" axis="0 -1 0" pos="0 0 0"
               range="-150 0"/>
        <geom name="thigh_geom" type="capsule" fromto="0 0 0 0 0 -0.45"
              size="0.05" friction="0.9"/>

        <body name="leg" pos="0 0 -0.7">
          <joint name="leg_joint" type="hinge" axis="0 -1 0" pos="0 0 0.25"
                 range="-150 0"/>
          <geom name="leg_geom" type="capsule" fromto="0 0 0.25 0 0 -0.25"
                size="0.04" friction="0.9"/>

          <body name="foot" pos="0.13 0 -0.35">
            <joint name="foot_joint" type="hinge" axis="0 -1 0" pos="-0.13 0 0.1"
                   range="-45 45"/>
            <geom name="foot_geom" type="capsule" fromto="-0.26 0 0.1 0.13 0 0.1"
                  size="0.06" friction="2.0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- unnamed, as in Gymnasium; action order thigh, leg, foot -->
  <actuator>
    <motor joint="thigh_joint" gear="200" ctrlrange="-1 1"/>
    <motor joint="leg_joint" gear="200" ctrlrange="-1 1"/>
    <motor joint="foot_joint" gear="200" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
