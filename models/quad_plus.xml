<!--
  uavctl "+" quadrotor (the paper's Fig. 1 layout): rotor 1 at +y, 2 at +x, 3 at -y, 4 at -x.
  F450-class numbers (DESIGN section 5): arm 0.225 m, about 1.5 kg, rotor thrust 0..8 N,
  first-order motor lag tau = 0.03 s, yaw reaction torque 0.016 N*m per N (Gazebo PX4 moment constant).

  Mass and inertia come from the geoms (no <inertial>). Compiled values (MuJoCo 4.0.1), checked by
  tests/test_plant.py:
    mass             1.5000 kg
    inertia (CoM)    Ixx 0.017511  Iyy 0.017511  Izz 0.032723 kg*m^2 (CoM 3.1 mm above the origin)
    hover thrust     m*g/4 = 3.67875 N per rotor (g = 9.81)

  Rotor reaction torque: rotors 1 and 3 spin counter-clockwise seen from above, so the air pushes the
  frame clockwise (-z); rotors 2 and 4 spin clockwise (+z). Hence gear "0 0 1 0 0 -k" on 1 and 3 and
  "0 0 1 0 0 +k" on 2 and 4: a positive yaw torque needs more thrust on 2 and 4.

  Contacts: only the hull and the four legs collide (arms, motors and props do not), which keeps
  collision detection cheap; a crash is judged by tilt and impact speed (uavctl/plant.py).

  Drag: only the hull ellipsoid takes part in MuJoCo's ellipsoid fluid model (the other geoms have
  fluidshape="none"), so the equivalent C*S is computed from its semi-axes (see uavctl/plant.py).
-->
<mujoco model="quad_plus">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="quad">
      <geom contype="1" conaffinity="1" friction="0.8 0.02 0.001" fluidshape="none"/>
      <default class="arm">
        <geom type="capsule" size="0.008" mass="0.05" contype="0" conaffinity="0" rgba="0.15 0.15 0.15 1"/>
      </default>
      <default class="motor">
        <geom type="cylinder" size="0.022 0.015" mass="0.10" contype="0" conaffinity="0" rgba="0.8 0.8 0.8 1"/>
      </default>
      <default class="prop">
        <geom type="cylinder" size="0.127 0.002" mass="0.01" contype="0" conaffinity="0" rgba="0.2 0.5 0.9 0.35"/>
      </default>
      <default class="leg">
        <geom type="sphere" size="0.012" mass="0.0125" rgba="0.1 0.1 0.1 1"/>
      </default>
      <default class="rotor">
        <general dyntype="filterexact" dynprm="0.03" gaintype="fixed" gainprm="1" biastype="none"
                 ctrlrange="0 8"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="quad" pos="0 0 1" childclass="quad">
      <freejoint name="root"/>
      <!-- hull: frame plates, flight controller, ESCs and battery lumped in one ellipsoid -->
      <geom name="hull" type="ellipsoid" size="0.12 0.12 0.05" mass="0.81" fluidshape="ellipsoid"
            rgba="0.9 0.3 0.1 1"/>
      <geom name="arm1" class="arm" fromto="0 0.05 0  0 0.225 0"/>
      <geom name="arm2" class="arm" fromto="0.05 0 0  0.225 0 0"/>
      <geom name="arm3" class="arm" fromto="0 -0.05 0  0 -0.225 0"/>
      <geom name="arm4" class="arm" fromto="-0.05 0 0  -0.225 0 0"/>
      <geom name="motor1" class="motor" pos="0 0.225 0.02"/>
      <geom name="motor2" class="motor" pos="0.225 0 0.02"/>
      <geom name="motor3" class="motor" pos="0 -0.225 0.02"/>
      <geom name="motor4" class="motor" pos="-0.225 0 0.02"/>
      <geom name="prop1" class="prop" pos="0 0.225 0.04"/>
      <geom name="prop2" class="prop" pos="0.225 0 0.04"/>
      <geom name="prop3" class="prop" pos="0 -0.225 0.04"/>
      <geom name="prop4" class="prop" pos="-0.225 0 0.04"/>
      <geom name="leg1" class="leg" pos="0.1 0.1 -0.1"/>
      <geom name="leg2" class="leg" pos="0.1 -0.1 -0.1"/>
      <geom name="leg3" class="leg" pos="-0.1 -0.1 -0.1"/>
      <geom name="leg4" class="leg" pos="-0.1 0.1 -0.1"/>
      <site name="imu" pos="0 0 0"/>
      <site name="rotor1" pos="0 0.225 0.04"/>
      <site name="rotor2" pos="0.225 0 0.04"/>
      <site name="rotor3" pos="0 -0.225 0.04"/>
      <site name="rotor4" pos="-0.225 0 0.04"/>
      <site name="sonar" pos="0 0 -0.06" zaxis="0 0 -1"/>
    </body>
  </worldbody>

  <actuator>
    <general name="rotor1" class="rotor" site="rotor1" gear="0 0 1 0 0 -0.016"/>
    <general name="rotor2" class="rotor" site="rotor2" gear="0 0 1 0 0 0.016"/>
    <general name="rotor3" class="rotor" site="rotor3" gear="0 0 1 0 0 -0.016"/>
    <general name="rotor4" class="rotor" site="rotor4" gear="0 0 1 0 0 0.016"/>
  </actuator>

  <sensor>
    <accelerometer name="accel" site="imu"/>
    <gyro name="gyro" site="imu"/>
    <magnetometer name="mag" site="imu"/>
    <framepos name="pos" objtype="xbody" objname="quad"/>
    <framequat name="quat" objtype="xbody" objname="quad"/>
    <framelinvel name="linvel" objtype="xbody" objname="quad"/>
    <rangefinder name="sonar" site="sonar"/>
  </sensor>

  <keyframe>
    <key name="hover" qpos="0 0 1 1 0 0 0" act="3.67875 3.67875 3.67875 3.67875" ctrl="3.67875 3.67875 3.67875 3.67875"/>
  </keyframe>
</mujoco>
