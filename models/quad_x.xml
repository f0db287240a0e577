<!--
  uavctl "X" quadrotor: the same F450-class vehicle as quad_plus.xml with its arms turned 45 degrees,
  numbered as PX4's quad X: rotor 1 front-right and 2 rear-left spin counter-clockwise (reaction torque
  -z), 3 front-left and 4 rear-right clockwise (+z). Arm 0.225 m, so each rotor sits at (+-0.1591, +-0.1591).
  The mixer builds its allocation from these sites and gears, so nothing else changes. Compiled (MuJoCo
  4.0.1): mass 1.5000 kg, inertia Ixx = Iyy = 0.017511, Izz = 0.032724 kg*m^2, hover 3.67875 N per rotor.
-->
<mujoco model="quad_x">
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
      <geom name="arm1" class="arm" fromto="0.0354 -0.0354 0  0.159099 -0.159099 0"/>
      <geom name="arm2" class="arm" fromto="-0.0354 0.0354 0  -0.159099 0.159099 0"/>
      <geom name="arm3" class="arm" fromto="0.0354 0.0354 0  0.159099 0.159099 0"/>
      <geom name="arm4" class="arm" fromto="-0.0354 -0.0354 0  -0.159099 -0.159099 0"/>
      <geom name="motor1" class="motor" pos="0.159099 -0.159099 0.02"/>
      <geom name="motor2" class="motor" pos="-0.159099 0.159099 0.02"/>
      <geom name="motor3" class="motor" pos="0.159099 0.159099 0.02"/>
      <geom name="motor4" class="motor" pos="-0.159099 -0.159099 0.02"/>
      <geom name="prop1" class="prop" pos="0.159099 -0.159099 0.04"/>
      <geom name="prop2" class="prop" pos="-0.159099 0.159099 0.04"/>
      <geom name="prop3" class="prop" pos="0.159099 0.159099 0.04"/>
      <geom name="prop4" class="prop" pos="-0.159099 -0.159099 0.04"/>
      <geom name="leg1" class="leg" pos="0.1 0.1 -0.1"/>
      <geom name="leg2" class="leg" pos="0.1 -0.1 -0.1"/>
      <geom name="leg3" class="leg" pos="-0.1 -0.1 -0.1"/>
      <geom name="leg4" class="leg" pos="-0.1 0.1 -0.1"/>
      <site name="imu" pos="0 0 0"/>
      <site name="rotor1" pos="0.159099 -0.159099 0.04"/>
      <site name="rotor2" pos="-0.159099 0.159099 0.04"/>
      <site name="rotor3" pos="0.159099 0.159099 0.04"/>
      <site name="rotor4" pos="-0.159099 -0.159099 0.04"/>
      <site name="sonar" pos="0 0 -0.06" zaxis="0 0 -1"/>
    </body>
  </worldbody>

  <actuator>
    <general name="rotor1" class="rotor" site="rotor1" gear="0 0 1 0 0 -0.016"/>
    <general name="rotor2" class="rotor" site="rotor2" gear="0 0 1 0 0 -0.016"/>
    <general name="rotor3" class="rotor" site="rotor3" gear="0 0 1 0 0 0.016"/>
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
