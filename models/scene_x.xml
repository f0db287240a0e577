<!-- The same scene with the "X" quadrotor (models/quad_x.xml). -->
<mujoco model="uavctl_scene_x">
  <!-- 1 kHz physics, semi-implicit Euler: at this step the drag's time constant (m / (rho*C*S*|V|), tens
       of seconds) is far longer than the step, so the implicit integrator MuJoCo suggests for fluid
       forces buys no stability here and costs ~40% more per step. Air at sea level: rho = 1.225 kg/m^3, dynamic viscosity 1.8e-5 Pa*s.
       magnetic: a mid-latitude Earth field (x north, z up), in gauss: 0.21 horizontal, -0.42 vertical. -->
  <option timestep="0.001" integrator="Euler" gravity="0 0 -9.81" density="1.225" viscosity="1.8e-5"
          wind="0 0 0" magnetic="0.21 0 -0.42"/>
  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>
  <include file="quad_x.xml"/>
  <worldbody>
    <light pos="0 0 10" dir="0 0 -1" directional="true"/>
    <geom name="ground" type="plane" size="50 50 0.1" rgba="0.55 0.6 0.55 1" friction="0.8 0.02 0.001"/>
  </worldbody>
</mujoco>
