<!--
  HalfCheetah: planar two-legged runner, equivalent to Gymnasium
  HalfCheetah-v4 (MuJoCo 2.2.2).

  Dynamics: Euler (joint damping implicit), dt 0.01, Newton, 100 iterations
  (env uses frame_skip 5). Geom masses come from the capsules and are then
  rescaled so the robot weighs 14 kg. Body geoms have conaffinity 0, so they
  only touch the floor (conaffinity 1), never each other.
  Visual elements carry no mass and do not collide.
-->
<mujoco model="half_cheetah">
  <compiler angle="radian" coordinate="local" inertiafromgeom="true"
            settotalmass="14"/>

  <option timestep="0.01" integrator="Euler" solver="Newton" iterations="100"
          tolerance="1e-8" gravity="0 0 -9.81"/>

  <size nstack="300000" nuser_geom="1"/>

  <default>
    <!-- every hinge is a stiff, damped spring about 0; limits explicit (2.2.2) -->
    <joint limited="true" armature="0.1" damping="0.01" stiffness="8"
           solreflimit="0.02 1" solimplimit="0 0.8 0.03"/>
    <geom contype="1" conaffinity="0" condim="3" friction="0.4 0.1 0.1"
          margin="0" solref="0.02 1" solimp="0 0.8 0.01" material="body_mat"/>
    <motor ctrllimited="true" ctrlrange="-1 1"/>
  </default>

  <visual>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.4 0.4 0.4" specular="0 0 0"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.45 0.6 0.8"
             rgb2="0.05 0.05 0.1" width="256" height="256"/>
    <texture name="checker" type="2d" builtin="checker" rgb1="0.2 0.3 0.4"
             rgb2="0.1 0.15 0.2" width="256" height="256" mark="edge"
             markrgb="0.4 0.45 0.5"/>
    <material name="floor_mat" texture="checker" texrepeat="60 60"
              reflectance="0.2"/>
    <material name="body_mat" rgba="0.8 0.6 0.4 1" specular="0.3" shininess="0.5"/>
  </asset>

  <worldbody>
    <light name="sun" directional="true" pos="0 0 5" dir="0 0 -1"
           diffuse="0.6 0.6 0.6" specular="0.1 0.1 0.1" castshadow="false"/>
    <geom name="floor" type="plane" pos="0 0 0" size="40 40 40"
          conaffinity="1" condim="3" material="floor_mat"/>

    <body name="torso" pos="0 0 0.7">
      <light name="spot" mode="trackcom" pos="0 -2 3" dir="0 0.5 -1"
             diffuse="0.7 0.7 0.7" specular="0.2 0.2 0.2" cutoff="60"
             exponent="2"/>
      <camera name="track" mode="trackcom" pos="0 -3 0.3" xyaxes="1 0 0 0 0 1"/>

      <!-- planar root; rootz has no ref, so qpos0 is 0 at height 0.7 -->
      <joint name="rootx" type="slide" axis="1 0 0" pos="0 0 0"
             limited="false" armature="0" damping="0" stiffness="0"/>
      <joint name="rootz" type="slide" axis="0 0 1" pos="0 0 0"
             limited="false" armature="0" damping="0" stiffness="0"/>
      <joint name="rooty" type="hinge" axis="0 1 0" pos="0 0 0"
             limited="false" armature="0" damping="0" stiffness="0"/>
      <geom name="torso" type="capsule" fromto="-0.5 0 0 0.5 0 0" size="0.046"/>
      <geom name="head" type="capsule" pos="0.6 0 0.1" axisangle="0 1 0 0.87"
            size="0.046 0.15"/>

      <!-- back leg -->
      <body name="bthigh" pos="-0.5 0 0">
        <joint name="bthigh" type="hinge" axis="0 1 0" pos="0 0 0"
               range="-0.52 1.05" stiffness="240" damping="6"/>
        <geom name="bthigh" type="capsule" pos="0.1 0 -0.13"
              axisangle="0 1 0 -3.8" size="0.046 0.145"/>
        <body name="bshin" pos="0.16 0 -0.25">
          <joint name="bshin" type="hinge" axis="0 1 0" pos="0 0 0"
                 range="-0.785 0.785" stiffness="180" damping="4.5"/>
          <geom name="bshin" type="capsule" pos="-0.14 0 -0.07"
                axisangle="0 1 0 -2.03" size="0.046 0.15"/>
          <body name="bfoot" pos="-0.28 0 -0.14">
            <joint name="bfoot" type="hinge" axis="0 1 0" pos="0 0 0"
                   range="-0.4 0.785" stiffness="120" damping="3"/>
            <geom name="bfoot" type="capsule" pos="0.03 0 -0.097"
                  axisangle="0 1 0 -0.27" size="0.046 0.094"/>
          </body>
        </body>
      </body>

      <!-- front leg -->
      <body name="fthigh" pos="0.5 0 0">
        <joint name="fthigh" type="hinge" axis="0 1 0" pos="0 0 0"
               range="-1 0.7" stiffness="180" damping="4.5"/>
        <geom name="fthigh" type="capsule" pos="-0.07 0 -0.12"
              axisangle="0 1 0 0.52" size="0.046 0.133"/>
        <body name="fshin" pos="-0.14 0 -0.24">
          <joint name="fshin" type="hinge" axis="0 1 0" pos="0 0 0"
                 range="-1.2 0.87" stiffness="120" damping="3"/>
          <geom name="fshin" type="capsule" pos="0.065 0 -0.09"
                axisangle="0 1 0 -0.6" size="0.046 0.106"/>
          <body name="ffoot" pos="0.13 0 -0.18">
            <joint name="ffoot" type="hinge" axis="0 1 0" pos="0 0 0"
                   range="-0.5 0.5" stiffness="60" damping="1.5"/>
            <geom name="ffoot" type="capsule" pos="0.045 0 -0.07"
                  axisangle="0 1 0 -0.6" size="0.046 0.07"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- action order: back thigh, shin, foot, then front -->
  <actuator>
    <motor name="bthigh" joint="bthigh" gear="120"/>
    <motor name="bshin" joint="bshin" gear="90"/>
    <motor name="bfoot" joint="bfoot" gear="60"/>
    <motor name="fthigh" joint="fthigh" gear="120"/>
    <motor name="fshin" joint="fshin" gear="60"/>
    <motor name="ffoot" joint="ffoot" gear="30"/>
  </actuator>
</mujoco>
