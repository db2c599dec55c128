<!--
  A three-wheeled omni-drive base (Festo Robotino 2 class), written for mjxrl from the public drive
  model: wheel radius 0.040 m, wheel centres 0.132 m from the base centre, 120 degrees apart
  (wheels 1, 2, 3 at 60, 180 and 300 degrees from the forward x axis), gear 16:1.

  The base moves in the plane (slide x, slide y, hinge yaw); 11 kg, a cylinder of radius 0.185 m.
  Each wheel is driven through the physics, not by setting the base's velocity:
  - rim_i: the wheel's rolling, as a slide joint along the wheel's drive direction d_i (its position
    is -r_w times the wheel angle); its armature is the wheel's and the gear-reflected rotor's
    inertia over r_w^2, its damping the gearbox's viscous loss.
  - motor_i: a velocity-controlled DC motor on the wheel (ctrl = wheel speed in rad/s, torque =
    kv (filtered ctrl - wheel speed), a first-order response, torque limited).
  - traction_i: the tyre's grip, a force at the contact point along d_i opposing the slip
    (contact velocity along d_i minus r_w times the wheel speed), stiff below the slip at which it
    saturates and limited by mu times the wheel's normal load (set by envs/omni/model.py from the
    centre of mass, which a payload moves).
  - roller_i: the free rollers' resistance, a small viscous force at the contact along the axle.
  The values marked "set by model.py" are placeholders replaced when the model is built.
-->
<mujoco model="omni">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="0.01" integrator="implicitfast" gravity="0 0 -9.81"/>

  <default>
    <default class="rim">
      <joint type="slide" armature="2.1" damping="6.25"/>
      <site type="sphere" size="0.005" group="4"/>
    </default>
    <default class="motor">
      <general dyntype="filterexact" dynprm="0.05" gaintype="fixed" gainprm="2" biastype="affine"
               biasprm="0 0 -2" ctrlrange="-5.41 5.41" forcerange="-1.0 1.0"/>
    </default>
    <default class="traction">
      <general gaintype="fixed" gainprm="0" biastype="affine" biasprm="0 0 -3000" ctrlrange="0 0"
               forcerange="-30 30" gear="1 0 0 0 0 0"/>
    </default>
    <default class="roller">
      <general gaintype="fixed" gainprm="0" biastype="affine" biasprm="0 0 -5" ctrlrange="0 0"
               gear="1 0 0 0 0 0"/>
    </default>
  </default>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.85 0.85 0.85" rgb2="0.75 0.75 0.75"
             width="512" height="512" mark="edge" markrgb="0.6 0.6 0.6"/>
    <material name="grid" texture="grid" texrepeat="4 4" texuniform="true"/>
  </asset>

  <worldbody>
    <light pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="10 10 0.1" material="grid" contype="0" conaffinity="0"/>
    <body name="base" pos="0 0 0.1">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="yaw" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="11" diaginertia="0.11 0.11 0.19"/>
      <geom name="chassis" type="cylinder" size="0.185 0.06" rgba="0.75 0.75 0.78 1" contype="0" conaffinity="0"/>
      <geom name="front" type="box" size="0.03 0.01 0.005" pos="0.15 0 0.065" rgba="0.9 0.2 0.1 1"
            contype="0" conaffinity="0"/>
      <!-- wheels (visual only; the rolling is the rim joints') -->
      <geom name="wheel1" type="cylinder" size="0.04 0.015" pos="0.066 0.1143 -0.06" euler="90 0 -30"
            rgba="0.2 0.2 0.2 1" contype="0" conaffinity="0"/>
      <geom name="wheel2" type="cylinder" size="0.04 0.015" pos="-0.132 0 -0.06" euler="90 0 90"
            rgba="0.2 0.2 0.2 1" contype="0" conaffinity="0"/>
      <geom name="wheel3" type="cylinder" size="0.04 0.015" pos="0.066 -0.1143 -0.06" euler="90 0 30"
            rgba="0.2 0.2 0.2 1" contype="0" conaffinity="0"/>
      <site name="roller1" pos="0.066 0.1143 -0.1" euler="0 0 60" group="4"/>
      <site name="roller2" pos="-0.132 0 -0.1" euler="0 0 180" group="4"/>
      <site name="roller3" pos="0.066 -0.1143 -0.1" euler="0 0 300" group="4"/>
      <body name="payload" pos="0 0 0.1">
        <!-- mass and position set by model.py (no payload: a negligible mass at the centre) -->
        <inertial pos="0 0 0" mass="1e-6" diaginertia="1e-9 1e-9 1e-9"/>
        <geom name="payload" type="box" size="0.06 0.06 0.04" rgba="0.2 0.4 0.8 1" contype="0" conaffinity="0"
              group="2"/>
      </body>
      <!-- rim i: slide along d_i = (-sin a_i, cos a_i); contact site's x axis along d_i -->
      <body name="rim1" pos="0.066 0.1143 -0.1">
        <inertial pos="0 0 0" mass="1e-6" diaginertia="1e-9 1e-9 1e-9"/>
        <joint name="rim1" class="rim" axis="-0.8660254 0.5 0"/>
        <site name="contact1" class="rim" euler="0 0 150"/>
      </body>
      <body name="rim2" pos="-0.132 0 -0.1">
        <inertial pos="0 0 0" mass="1e-6" diaginertia="1e-9 1e-9 1e-9"/>
        <joint name="rim2" class="rim" axis="0 -1 0"/>
        <site name="contact2" class="rim" euler="0 0 270"/>
      </body>
      <body name="rim3" pos="0.066 -0.1143 -0.1">
        <inertial pos="0 0 0" mass="1e-6" diaginertia="1e-9 1e-9 1e-9"/>
        <joint name="rim3" class="rim" axis="0.8660254 0.5 0"/>
        <site name="contact3" class="rim" euler="0 0 30"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <general name="motor1" class="motor" joint="rim1" gear="-25"/>
    <general name="motor2" class="motor" joint="rim2" gear="-25"/>
    <general name="motor3" class="motor" joint="rim3" gear="-25"/>
    <general name="traction1" class="traction" site="contact1"/>
    <general name="traction2" class="traction" site="contact2"/>
    <general name="traction3" class="traction" site="contact3"/>
    <general name="roller1" class="roller" site="roller1"/>
    <general name="roller2" class="roller" site="roller2"/>
    <general name="roller3" class="roller" site="roller3"/>
  </actuator>
</mujoco>
