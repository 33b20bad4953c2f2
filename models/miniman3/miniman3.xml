<!--
  MINIMAN III-class piezoelectric stick-slip micro-robot (the robot alone; scene.xml adds the plate).

  A platform stands on three quartered-electrode piezo tube legs with ruby ball feet. Each tube tip
  bends in two axes (body x and body y); a tube is modelled as its first bending mode: the foot is a
  lumped tip mass on two slide joints whose stiffness is the tube's cantilever stiffness 3EI/L^3,
  and each electrode pair is a force actuator whose gain (N/V) is the tube stiffness times the free
  tip deflection per volt. Voltage in, deflection k*g*V/k = g*V out at equilibrium.

  SI units throughout (m, kg, s, N, V). Every identified value carries a Reference or Estimate
  comment; README.md has the table with the reasoning.
-->
<mujoco model="miniman3">
  <compiler angle="radian" autolimits="true" meshdir="assets"/>

  <asset>
    <mesh name="platform" file="platform.stl"/>
    <mesh name="tube" file="tube.stl"/>
    <mesh name="led" file="led.stl"/>
    <material name="aluminium" rgba="0.72 0.74 0.78 1"/>
    <material name="pzt" rgba="0.25 0.25 0.27 1"/>
    <material name="ruby" rgba="0.75 0.05 0.15 1"/>
    <material name="led" rgba="1 0.15 0.1 1" emission="1"/>
  </asset>

  <default>
    <default class="miniman3">
      <default class="visual">
        <geom type="mesh" contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="collision">
        <!-- Foot priority 1: the foot's friction and solref are the ones used against the plate.
             solref time constant 4 us = 2 timesteps (README, "Numerical convergence"). -->
        <geom group="3" condim="3" priority="1" solref="4e-6 1"/>
        <default class="foot">
          <!-- Estimate: ruby (Al2O3) ball on float glass, dry, mu ~ 0.15 (sapphire-on-glass
               tribology reports 0.1-0.2). -->
          <geom type="sphere" size="0.0005" material="ruby" friction="0.15 0 0"/>
        </default>
      </default>
      <default class="tube">
        <!-- Estimate: first bending mode of the PZT tube (see README: L = 15 mm, D = 2.2 mm,
             h = 0.25 mm, Y = 63 GPa). stiffness = 3*Y*I/L^3 = 4.14e4 N/m; damping for Q ~ 50
             (zeta = 0.01): c = 2*zeta*sqrt(k*m_tip) = 0.0273 N*s/m. armature 0: the tip mass is
             the foot body. -->
        <joint type="slide" stiffness="41440" damping="0.0273" range="-2e-5 2e-5"
               limited="false"/>
      </default>
      <default class="piezo">
        <!-- Estimate: gain = k * g with free tip deflection g = 2*sqrt(2)*|d31|*L^2/(pi*D*h)
             = 6.26e-8 m/V (d31 = -1.7e-10 m/V, PZT-5A, Reference: manufacturer data), so
             k*g = 2.594e-3 N/V. Reference: rated +-150 V for thin-wall tube actuators. -->
        <general gainprm="2.594e-3" ctrlrange="-150 150" ctrllimited="true"/>
      </default>
    </default>
  </default>

  <worldbody>
    <!-- Platform centre 17.5 mm above the plate: foot radius 0.5 mm + tube 15 mm + half the
         4 mm platform. -->
    <body name="platform" pos="0 0 0.0175" childclass="miniman3">
      <freejoint name="root"/>
      <!-- Estimate: 11.87 g platform (aluminium body, PCB, connectors, the three tubes' mass);
           with the three 45 mg tips the robot weighs 12.0 g, "a few cm^3" (Reference: the
           paper's platform description). Inertia of a 22 mm x 4 mm disc of that mass. -->
      <inertial pos="0 0 0" mass="0.01187" diaginertia="3.8e-7 3.8e-7 7.14e-7"/>
      <geom name="platform_visual" class="visual" mesh="platform" material="aluminium"/>
      <site name="platform_center" pos="0 0 0.002" size="0.0005"/>
      <!-- Four LEDs on top for the CCD camera (Reference: the paper, Section V-A); an asymmetric
           pattern so that the heading is unambiguous. -->
      <geom name="led0" class="visual" mesh="led" material="led" pos="0.006 0 0.002"/>
      <geom name="led1" class="visual" mesh="led" material="led" pos="0 0.006 0.002"/>
      <geom name="led2" class="visual" mesh="led" material="led" pos="-0.006 0 0.002"/>
      <geom name="led3" class="visual" mesh="led" material="led" pos="0 -0.003 0.002"/>
      <site name="led0" pos="0.006 0 0.0025" size="0.0003"/>
      <site name="led1" pos="0 0.006 0.0025" size="0.0003"/>
      <site name="led2" pos="-0.006 0 0.0025" size="0.0003"/>
      <site name="led3" pos="0 -0.003 0.0025" size="0.0003"/>

      <!-- Legs at 8 mm radius, 120 degrees apart, leg0 on +y (Estimate: fits a 22 mm platform).
           Each tube hangs from the platform's underside (z = -2 mm); its foot centre is 15 mm
           lower. -->
      <body name="leg0" pos="0 0.008 -0.002">
        <geom name="tube0" class="visual" mesh="tube" material="pzt" pos="0 0 -0.015"/>
        <body name="foot0" pos="0 0 -0.015">
          <!-- Estimate: tip mass = 0.2427 * tube mass (first-mode effective mass of a
               cantilever) + ruby ball = 0.2427 * 0.178 g + 2.1 mg = 45 mg. -->
          <inertial pos="0 0 0" mass="4.5e-5" diaginertia="1e-12 1e-12 1e-12"/>
          <joint name="leg0_x" class="tube" axis="1 0 0"/>
          <joint name="leg0_y" class="tube" axis="0 1 0"/>
          <geom name="foot0" class="foot"/>
        </body>
      </body>
      <body name="leg1" pos="-0.006928 -0.004 -0.002">
        <geom name="tube1" class="visual" mesh="tube" material="pzt" pos="0 0 -0.015"/>
        <body name="foot1" pos="0 0 -0.015">
          <inertial pos="0 0 0" mass="4.5e-5" diaginertia="1e-12 1e-12 1e-12"/>
          <joint name="leg1_x" class="tube" axis="1 0 0"/>
          <joint name="leg1_y" class="tube" axis="0 1 0"/>
          <geom name="foot1" class="foot"/>
        </body>
      </body>
      <body name="leg2" pos="0.006928 -0.004 -0.002">
        <geom name="tube2" class="visual" mesh="tube" material="pzt" pos="0 0 -0.015"/>
        <body name="foot2" pos="0 0 -0.015">
          <inertial pos="0 0 0" mass="4.5e-5" diaginertia="1e-12 1e-12 1e-12"/>
          <joint name="leg2_x" class="tube" axis="1 0 0"/>
          <joint name="leg2_y" class="tube" axis="0 1 0"/>
          <geom name="foot2" class="foot"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <general name="leg0_x" class="piezo" joint="leg0_x"/>
    <general name="leg0_y" class="piezo" joint="leg0_y"/>
    <general name="leg1_x" class="piezo" joint="leg1_x"/>
    <general name="leg1_y" class="piezo" joint="leg1_y"/>
    <general name="leg2_x" class="piezo" joint="leg2_x"/>
    <general name="leg2_y" class="piezo" joint="leg2_y"/>
  </actuator>

  <sensor>
    <framepos name="platform_pos" objtype="site" objname="platform_center"/>
    <framequat name="platform_quat" objtype="site" objname="platform_center"/>
    <jointpos name="leg0_x_pos" joint="leg0_x"/>
    <jointpos name="leg0_y_pos" joint="leg0_y"/>
    <jointpos name="leg1_x_pos" joint="leg1_x"/>
    <jointpos name="leg1_y_pos" joint="leg1_y"/>
    <jointpos name="leg2_x_pos" joint="leg2_x"/>
    <jointpos name="leg2_y_pos" joint="leg2_y"/>
  </sensor>
</mujoco>
