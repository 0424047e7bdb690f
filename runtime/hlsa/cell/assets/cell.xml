<!--
  The strut cell of Lima & Saridis's case study: a PUMA 560 with a parallel-jaw
  gripper, a table, a strut lying on it, a stereo pair 2 m above the table with
  a 0.5 m baseline, and the room's lights.

  The arm's bodies follow the standard Denavit-Hartenberg convention with
  Corke's parameters (Robotics Toolbox, mdl_puma560): body i carries joint i,
  whose axis is z of frame i-1, and sits in body i-1 at Tz(d) Tx(a) Rx(alpha)
  of link i-1. Joint angle 0 is DH theta 0. Inertial data are Armstrong's, as
  Corke gives them (link frames turned into body frames); armature, damping and
  friction loss are the motors' inertia, viscous and Coulomb friction reflected
  through the gear ratios. Frame 0 of the arm is 0.66 m above the floor.

  Lengths in metres, masses in kilograms. The Python side (hlsa.cell.physics)
  changes actuator gains per algorithm and perturbs masses and friction per
  episode; everything else is here.
-->
<mujoco model="strut_cell">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="5"/>

  <visual>
    <global offwidth="640" offheight="480"/>
    <headlight ambient="0.05 0.05 0.05" diffuse="0 0 0" specular="0 0 0"/>
  </visual>

  <default>
    <geom solref="0.01 1" solimp="0.95 0.99 0.001"/>
    <default class="link">
      <geom type="capsule" contype="0" conaffinity="0" group="1" rgba="0.78 0.78 0.74 1"/>
    </default>
    <default class="finger">
      <geom type="box" contype="1" conaffinity="1" condim="6" friction="0.5 0.02 0.002"
            rgba="0.25 0.25 0.28 1"/>
    </default>
  </default>

  <asset>
    <texture name="floor" type="2d" builtin="checker" width="256" height="256"
             rgb1="0.32 0.32 0.34" rgb2="0.28 0.28 0.30"/>
    <material name="floor" texture="floor" texrepeat="6 6"/>
    <material name="table" rgba="0.20 0.17 0.14 1"/>
    <material name="strut" rgba="0.85 0.82 0.70 1" specular="0.3"/>
    <material name="cap" rgba="0.95 0.25 0.15 1" emission="0.2"/>
    <material name="band" rgba="0.15 0.35 0.90 1" emission="0.1"/>
  </asset>

  <worldbody>
    <light name="ceiling" pos="0.62 -0.15 3.2" dir="0 0 -1" directional="false"
           diffuse="0.9 0.9 0.9" specular="0.2 0.2 0.2" castshadow="false"/>
    <light name="emergency" pos="-1.5 1.5 2.5" dir="0.6 -0.6 -0.5" directional="true"
           diffuse="0.08 0.08 0.06" specular="0 0 0" castshadow="false"/>
    <geom name="floor" type="plane" size="3 3 0.1" material="floor" contype="0" conaffinity="0"/>

    <!-- the table: top at z = 0.30 -->
    <geom name="table" type="box" pos="0.62 -0.15 0.28" size="0.35 0.45 0.02" material="table"
          contype="1" conaffinity="1" friction="0.6 0.005 0.0001"/>
    <geom type="box" pos="0.62 -0.15 0.13" size="0.30 0.40 0.13" material="table" contype="0"
          conaffinity="0" group="1"/>

    <!-- the stereo pair: 2 m above the table, 0.5 m apart along x, looking straight down
         (image up = world +y); fovy matches a focal length of 1200 px over 480 rows -->
    <camera name="left" pos="0.37 -0.15 2.30" xyaxes="1 0 0 0 1 0" fovy="22.620"/>
    <camera name="right" pos="0.87 -0.15 2.30" xyaxes="1 0 0 0 1 0" fovy="22.620"/>
    <camera name="overview" pos="1.9 -1.6 1.5" xyaxes="0.7 0.7 0 -0.3 0.3 0.9" fovy="45"/>

    <!-- the pedestal and the PUMA 560 -->
    <geom type="cylinder" pos="0 0 0.33" size="0.10 0.33" rgba="0.35 0.35 0.38 1" contype="0"
          conaffinity="0" group="1"/>
    <body name="link1" pos="0 0 0.66">
      <joint name="j1" axis="0 0 1" range="-2.7925 2.7925" armature="0.784" damping="5.80"
             frictionloss="26.0"/>
      <inertial pos="0 0 0" mass="5.0" diaginertia="0.18 0.18 0.35"/>
      <geom class="link" fromto="0 0 -0.12 0 0 0.05" size="0.09"/>
      <body name="link2" quat="0.70710678 0.70710678 0 0">
        <joint name="j2" axis="0 0 1" range="-0.7854 3.9270" armature="2.325" damping="9.50"
               frictionloss="10.6"/>
        <inertial pos="0.068 0.006 0.2275" mass="17.4" diaginertia="0.13 0.524 0.539"/>
        <geom class="link" fromto="0 0 0 0 0 0.16" size="0.08"/>
        <geom class="link" fromto="0 0 0.17 0.4318 0 0.17" size="0.06"/>
        <body name="link3" pos="0.4318 0 0">
          <joint name="j3" axis="0 0 1" range="-3.9270 0.7854" armature="0.577" damping="3.98"
                 frictionloss="6.36"/>
          <inertial pos="0 0.07 0.16415" quat="0.70710678 -0.70710678 0 0" mass="4.8"
                    diaginertia="0.066 0.086 0.021"/>
          <geom class="link" fromto="0 0 0.17 0.0203 0 0.15005" size="0.055"/>
          <body name="link4" pos="0.0203 0 0.15005" quat="0.70710678 -0.70710678 0 0">
            <joint name="j4" axis="0 0 1" range="-1.9199 2.9671" armature="0.191" damping="0.412"
                   frictionloss="1.07"/>
            <inertial pos="0 0 0.4508" quat="0.70710678 0.70710678 0 0" mass="0.82"
                      diaginertia="0.0018 0.0013 0.0018"/>
            <geom class="link" fromto="0 0 0 0 0 0.38" size="0.04"/>
            <body name="link5" pos="0 0 0.4318" quat="0.70710678 0.70710678 0 0">
              <joint name="j5" axis="0 0 1" range="-1.7453 1.7453" armature="0.171"
                     damping="0.427" frictionloss="0.85"/>
              <inertial pos="0 0 0" quat="0.70710678 -0.70710678 0 0" mass="0.34"
                        diaginertia="0.0003 0.0004 0.0003"/>
              <geom class="link" fromto="0 0 -0.035 0 0 0.035" size="0.035"/>
              <body name="link6" quat="0.70710678 -0.70710678 0 0">
                <joint name="j6" axis="0 0 1" range="-4.6426 4.6426" armature="0.194"
                       damping="0.216" frictionloss="0.55"/>
                <inertial pos="0 0 0.032" mass="0.09" diaginertia="0.00015 0.00015 0.00004"/>
                <site name="flange" pos="0 0 0" size="0.005"/>
                <geom class="link" fromto="0 0 0.02 0 0 0.05" size="0.03"/>
                <!-- the compliance device between flange and gripper: three slides whose
                     stiffness and damping each grasping algorithm sets (stiff for e5) -->
                <body name="wrist" pos="0 0 0.05">
                  <inertial pos="0 0 0" mass="0.15" diaginertia="1e-4 1e-4 1e-4"/>
                  <joint name="cx" type="slide" axis="1 0 0" range="-0.025 0.025"
                         stiffness="20000" damping="200" armature="0.02"/>
                  <joint name="cy" type="slide" axis="0 1 0" range="-0.025 0.025"
                         stiffness="20000" damping="200" armature="0.02"/>
                  <joint name="cz" type="slide" axis="0 0 1" range="-0.025 0.01"
                         stiffness="20000" damping="200" armature="0.02"/>
                <!-- the gripper: a palm and two fingers closing along x of frame 6 -->
                <body name="palm" pos="0 0 0.02">
                  <inertial pos="0 0 0" mass="0.8" diaginertia="0.0015 0.0010 0.0012"/>
                  <geom name="palm" type="box" size="0.07 0.025 0.02" rgba="0.30 0.30 0.33 1"
                        contype="1" conaffinity="1"/>
                  <body name="finger_l" pos="-0.056 0 0.075">
                    <joint name="finger_l" type="slide" axis="1 0 0" range="0 0.05" damping="5"
                           armature="0.05"/>
                    <inertial pos="0 0 0" mass="0.08" diaginertia="2e-5 2e-5 1e-5"/>
                    <geom name="finger_l" class="finger" size="0.006 0.015 0.045"/>
                  </body>
                  <body name="finger_r" pos="0.056 0 0.075">
                    <joint name="finger_r" type="slide" axis="-1 0 0" range="0 0.05" damping="5"
                           armature="0.05"/>
                    <inertial pos="0 0 0" mass="0.08" diaginertia="2e-5 2e-5 1e-5"/>
                    <geom name="finger_r" class="finger" size="0.006 0.015 0.045"/>
                  </body>
                </body>
                </body>
                <!-- the tool centre point: where the strut's axis is when it is held -->
                <site name="tcp" pos="0 0 0.175" size="0.006" rgba="0 1 0 0.5"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>

    <!-- the strut's cradle: four low stops near its ends that keep it from rolling or
         sliding sideways (placed with the strut every episode) -->
    <body name="cradle" mocap="true" pos="0.62 -0.15 0.30">
      <geom type="box" pos="0.027 0.13 0.006" size="0.004 0.015 0.006" rgba="0.1 0.1 0.1 1"
            contype="1" conaffinity="1"/>
      <geom type="box" pos="-0.027 0.13 0.006" size="0.004 0.015 0.006" rgba="0.1 0.1 0.1 1"
            contype="1" conaffinity="1"/>
      <geom type="box" pos="0.027 -0.13 0.006" size="0.004 0.015 0.006" rgba="0.1 0.1 0.1 1"
            contype="1" conaffinity="1"/>
      <geom type="box" pos="-0.027 -0.13 0.006" size="0.004 0.015 0.006" rgba="0.1 0.1 0.1 1"
            contype="1" conaffinity="1"/>
    </body>

    <!-- the strut: a cylinder of 4 cm diameter and 30 cm length, lying on the table; the
         red patches near its ends (caps) and the four blue ones along it (bands) are what
         the stereo algorithms look for -->
    <body name="strut" pos="0.62 -0.15 0.32" quat="0.70710678 0.70710678 0 0">
      <freejoint name="strut"/>
      <inertial pos="0 0 0" mass="0.5" diaginertia="0.0038 0.0038 0.0001"/>
      <geom name="strut" type="cylinder" size="0.02 0.15" material="strut" contype="1"
            conaffinity="1" condim="6" friction="0.5 0.02 0.002"/>
      <!-- the markers: flat patches on the strut's top (local -y is up) -->
      <geom type="box" pos="0 -0.0205 0.142" size="0.004 0.0005 0.004" material="cap"
            contype="0" conaffinity="0"/>
      <geom type="box" pos="0 -0.0205 -0.142" size="0.004 0.0005 0.004" material="cap"
            contype="0" conaffinity="0"/>
      <geom type="box" pos="0 -0.0205 -0.10" size="0.004 0.0005 0.004" material="band"
            contype="0" conaffinity="0"/>
      <geom type="box" pos="0 -0.0205 -0.05" size="0.004 0.0005 0.004" material="band"
            contype="0" conaffinity="0"/>
      <geom type="box" pos="0 -0.0205 0.05" size="0.004 0.0005 0.004" material="band"
            contype="0" conaffinity="0"/>
      <geom type="box" pos="0 -0.0205 0.10" size="0.004 0.0005 0.004" material="band"
            contype="0" conaffinity="0"/>
    </body>
  </worldbody>

  <contact>
    <exclude body1="palm" body2="finger_l"/>
    <exclude body1="palm" body2="finger_r"/>
  </contact>

  <actuator>
    <!-- joint servos: force = kp (ctrl - q) - kv qdot; the Python side sets kp and kv per
         algorithm and adds the feed-forward torques in qfrc_applied -->
    <general name="j1" biastype="affine" joint="j1" gainprm="4000" biasprm="0 -4000 -200" forcerange="-400 400"/>
    <general name="j2" biastype="affine" joint="j2" gainprm="8000" biasprm="0 -8000 -400" forcerange="-600 600"/>
    <general name="j3" biastype="affine" joint="j3" gainprm="3000" biasprm="0 -3000 -150" forcerange="-300 300"/>
    <general name="j4" biastype="affine" joint="j4" gainprm="300" biasprm="0 -300 -15" forcerange="-60 60"/>
    <general name="j5" biastype="affine" joint="j5" gainprm="300" biasprm="0 -300 -15" forcerange="-60 60"/>
    <general name="j6" biastype="affine" joint="j6" gainprm="200" biasprm="0 -200 -10" forcerange="-60 60"/>
    <position name="finger_l" joint="finger_l" kp="800" ctrlrange="0 0.05" forcerange="-30 30"/>
    <position name="finger_r" joint="finger_r" kp="800" ctrlrange="0 0.05" forcerange="-30 30"/>
  </actuator>
</mujoco>
