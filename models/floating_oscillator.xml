<!--
  Floating oscillator of Liu, Garimella & Yao (eqs. 1-3): two carts on a slide rail joined by a spring.
  Cart 1 is the free mass m1 (output y1); cart 2 is the forced mass m2, driven by the DC motor.

  The numbers here are the defaults of fosc_mj.plant.params.PlantParams; tests/test_model.py proves the two
  agree, and fosc_mj.plant.model.load() rewrites every one of them from PlantParams through mujoco.MjSpec.
  Units: SI (kg, m, s, N, V).
-->
<mujoco model="floating_oscillator">
  <compiler autolimits="true"/>
  <!-- implicitfast at 1 ms: the paper's 1 kHz loop, stable with the motor's back-EMF damping. -->
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81">
    <!-- The carts never touch anything in the design model: contacts off. -->
    <flag contact="disable"/>
  </option>

  <default>
    <geom contype="0" conaffinity="0"/>
  </default>

  <visual>
    <global offwidth="960" offheight="540"/>
  </visual>

  <asset>
    <material name="rail_metal" rgba="0.55 0.57 0.6 1"/>
    <material name="cart1_paint" rgba="0.15 0.45 0.85 1"/>
    <material name="cart2_paint" rgba="0.85 0.35 0.15 1"/>
    <material name="spring_steel" rgba="0.2 0.7 0.3 1"/>
  </asset>

  <worldbody>
    <light name="key_light" pos="0 -1 1.5" dir="0 0.6 -1"/>
    <camera name="side_view" pos="0.1 -0.9 0.25" xyaxes="1 0 0 0 0.25 1"/>
    <geom name="rail" type="box" size="0.6 0.02 0.01" pos="0.1 0 -0.01" material="rail_metal"/>

    <!-- Cart 1, the free mass m1 (paper: 1.039 kg); y1 is its displacement. -->
    <body name="cart1" pos="0 0 0.03">
      <joint name="y1" type="slide" axis="1 0 0" damping="2" frictionloss="1.034126"/>
      <geom name="cart1_box" type="box" size="0.04 0.03 0.02" mass="1.039" material="cart1_paint"/>
      <site name="spring_anchor1" pos="0.04 0 0"/>
    </body>

    <!-- Cart 2, the forced mass m2 (paper: 2.0911 kg), driven by the motor; y2 is its displacement. -->
    <body name="cart2" pos="0.2 0 0.03">
      <joint name="y2" type="slide" axis="1 0 0" damping="3" frictionloss="1.034126"/>
      <geom name="cart2_box" type="box" size="0.05 0.035 0.025" mass="2.0911" material="cart2_paint"/>
      <site name="spring_anchor2" pos="-0.05 0 0"/>
    </body>
  </worldbody>

  <tendon>
    <!-- The spring of eq. (1): force k (y2 - y1) in joint coordinates (paper: k = 130 N/m). -->
    <fixed name="spring" stiffness="130" springlength="0">
      <joint joint="y2" coef="1"/>
      <joint joint="y1" coef="-1"/>
    </fixed>
    <!-- Drawing only: no stiffness, damping or limit, so it adds no force. -->
    <spatial name="spring_drawing" width="0.006" material="spring_steel">
      <site site="spring_anchor1"/>
      <site site="spring_anchor2"/>
    </spatial>
  </tendon>

  <actuator>
    <!-- DC motor of eq. (2): F = a1 u - a2 y2dot, u saturated at +-6 V (gain a1 in N/V, bias -a2 in N s/m). -->
    <general name="motor" joint="y2" gainprm="1.723543" biastype="affine" biasprm="0 0 -7.723564"
             ctrlrange="-6 6"/>
  </actuator>

  <sensor>
    <jointpos name="y1_pos" joint="y1"/>
    <jointpos name="y2_pos" joint="y2"/>
    <jointvel name="y1_vel" joint="y1"/>
    <jointvel name="y2_vel" joint="y2"/>
    <actuatorfrc name="motor_force" actuator="motor"/>
  </sensor>
</mujoco>
