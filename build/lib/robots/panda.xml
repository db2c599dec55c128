<!--
  Franka Emika Panda, written for mjxrl from Franka's published modified-DH kinematics and limits.

  Body frames follow the modified DH convention T = RotX(alpha) TransX(a) RotZ(q) TransZ(d):
  each body sits at pos = (a, -d sin(alpha), d cos(alpha)) with quat = RotX(alpha) in its parent
  and rotates about its local z axis.
  Masses and centres of mass: the identified values of Gaz et al. 2019 (RA-L 4(4):4147-4154);
  rotational inertia: the diagonal of their identified tensors (off-diagonal terms dropped).
  Collision geometry: capsules along each link and the hand (no meshes).
  Actuators: velocity servos (force = kv (ctrl - qdot)) with gravity compensation on every link,
  so ctrl is a joint-velocity command in rad/s. The servos are not clamped to the torque limits
  [87, 87, 87, 87, 12, 12, 12] N m: under implicit integration at 10 ms, clamping a servo this stiff
  makes it oscillate. Ramped commands at max_speed 0.2 stay within those limits (tests check it).
  Joint limit constraints are declared here; the reach environment enforces the limits in its
  velocity command instead and disables the constraint rows (see envs/panda/reach.py).
-->
<mujoco model="panda">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.01" integrator="implicitfast"/>

  <default>
    <default class="panda">
      <joint armature="0.1" damping="0"/>
      <geom type="capsule" contype="1" conaffinity="0" group="3" rgba="0.95 0.95 0.95 1"/>
      <site group="4"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="1.5 1.5 0.05" rgba="0.3 0.35 0.4 1" contype="0" conaffinity="0"/>
    <body name="link0" childclass="panda">
      <inertial mass="0.629769" pos="-0.041018 -0.00014 0.049974" diaginertia="0.00315 0.00388 0.004285"/>
      <geom name="link0_c" fromto="-0.06 0 0.03 0 0 0.2" size="0.08"/>
      <body name="link1" gravcomp="1" pos="0 0 0.333">
        <inertial mass="4.970684" pos="0.003875 0.002081 -0.04762" diaginertia="0.70337 0.70661 0.009117"/>
        <joint name="joint1" range="-2.8973 2.8973"/>
        <geom name="link1_c" fromto="0 0 -0.19 0 0 -0.03" size="0.065"/>
        <body name="link2" gravcomp="1" quat="0.70710678 -0.70710678 0 0">
          <inertial mass="0.646926" pos="-0.003141 -0.02872 0.003495" diaginertia="0.007962 0.02811 0.025995"/>
          <joint name="joint2" range="-1.7628 1.7628"/>
          <geom name="link2_c" fromto="0 0 -0.06 0 0 0.06" size="0.065"/>
          <body name="link3" gravcomp="1" pos="0 -0.316 0" quat="0.70710678 0.70710678 0 0">
            <inertial mass="3.228604" pos="0.027518 0.039252 -0.066502" diaginertia="0.037242 0.036155 0.01083"/>
            <joint name="joint3" range="-2.8973 2.8973"/>
            <geom name="link3_c" fromto="0 0 -0.2 0 0 -0.06" size="0.06"/>
            <body name="link4" gravcomp="1" pos="0.0825 0 0" quat="0.70710678 0.70710678 0 0">
              <inertial mass="3.587895" pos="-0.05317 0.104419 0.027454" diaginertia="0.025853 0.019552 0.028323"/>
              <joint name="joint4" range="-3.0718 -0.0698"/>
              <geom name="link4_c" fromto="0 0 -0.055 0 0 0.055" size="0.06"/>
              <body name="link5" gravcomp="1" pos="-0.0825 0.384 0" quat="0.70710678 -0.70710678 0 0">
                <inertial mass="1.225946" pos="-0.011953 0.041065 -0.038437" diaginertia="0.035549 0.029474 0.008627"/>
                <joint name="joint5" range="-2.8973 2.8973"/>
                <geom name="link5_c" fromto="0 0 -0.26 0 0 -0.1" size="0.055"/>
                <geom name="link5_c2" fromto="0 0.08 -0.1 0 0.08 -0.02" size="0.045"/>
                <body name="link6" gravcomp="1" quat="0.70710678 0.70710678 0 0">
                  <inertial mass="1.666555" pos="0.060149 -0.014117 -0.010517" diaginertia="0.001964 0.004354 0.005433"/>
                  <joint name="joint6" range="-0.0175 3.7525"/>
                  <geom name="link6_c" fromto="0 0 -0.04 0 0 0.03" size="0.055"/>
                  <geom name="link6_c2" fromto="0.0 0 0 0.088 0 0" size="0.045"/>
                  <body name="link7" gravcomp="1" pos="0.088 0 0" quat="0.70710678 0.70710678 0 0">
                    <inertial mass="0.735522" pos="0.010517 -0.004252 0.061597" diaginertia="0.012516 0.010027 0.004815"/>
                    <joint name="joint7" range="-2.8973 2.8973"/>
                    <geom name="link7_c" fromto="0 0 -0.02 0 0 0.08" size="0.05"/>
                    <site name="flange" pos="0 0 0.107"/>
                    <body name="hand" gravcomp="1" pos="0 0 0.107" quat="0.92387953 0 0 -0.38268343">
                      <inertial mass="0.73" pos="0 0 0.03" diaginertia="0.001 0.0025 0.0017"/>
                      <geom name="hand_c" fromto="0 -0.09 0.03 0 0.09 0.03" size="0.03"/>
                      <geom name="finger_left_c" fromto="0 0.02 0.06 0 0.02 0.1" size="0.012"/>
                      <geom name="finger_right_c" fromto="0 -0.02 0.06 0 -0.02 0.1" size="0.012"/>
                      <site name="gripper" pos="0 0 0.1034"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <velocity name="v1" joint="joint1" kv="150" ctrlrange="-2.175 2.175"/>
    <velocity name="v2" joint="joint2" kv="150" ctrlrange="-2.175 2.175"/>
    <velocity name="v3" joint="joint3" kv="150" ctrlrange="-2.175 2.175"/>
    <velocity name="v4" joint="joint4" kv="150" ctrlrange="-2.175 2.175"/>
    <velocity name="v5" joint="joint5" kv="30" ctrlrange="-2.61 2.61"/>
    <velocity name="v6" joint="joint6" kv="30" ctrlrange="-2.61 2.61"/>
    <velocity name="v7" joint="joint7" kv="30" ctrlrange="-2.61 2.61"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 0 0 -1.5708 0 1.5708 -0.7853" ctrl="0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
