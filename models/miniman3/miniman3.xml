<!--
  MINIMAN III-class piezoelectric stick-slip micro-robot: the robot alone (scene.xml adds the
  glass plate, lights and cameras).

  A brass platform stands on three quartered-electrode PZT tube legs with ruby ball feet. The three
  tubes are identical parts mounted symmetrically, so each tube's two electrode pairs bend its tip
  radially and tangentially with respect to the platform centre. A tube is modelled by its first bending mode: the
  foot is the modal tip mass on two slide joints whose stiffness is the cantilever stiffness
  3*Y*I/L^3, and each electrode pair is a force actuator of gain k*g (N/V), with g the free tip
  deflection per volt, so that a held voltage V deflects the free tip by g*V. The amplifier's
  bandwidth is a first-order filter on the voltage (actuator dynamics "filterexact").

  SI units throughout (m, kg, s, N, V). Every identified value has a Reference or Estimate comment;
  README.md has the parameter table with the derivations. stickslip_mj/params.py derives the same
  numbers from geometry and material, and tests/test_model.py checks that the two agree.
-->
<mujoco model="miniman3">
  <compiler angle="radian" autolimits="true" meshdir="assets"/>

  <!-- timestep 2 us, elliptic cones, impratio 1e8, no no-slip pass: the cheapest setting
       within 2% of the finest at the regular drive points (README.md, "Numerical
       convergence"). With the friction rows' deadbeat damping (scene.xml's contact pairs) a
       foot holding the full cone mu N creeps 9.6 nm/s at impratio 1e8 (docs/contact.md).
       PGS at tolerance 1e-6: the cheapest solver setting within that rule whose feet stay
       stuck at rest, Newton's steps to 5e-10 at 0.84 of its cost (docs/solver.md). -->
  <option timestep="2e-6" integrator="implicitfast" cone="elliptic" impratio="1e8"
          solver="PGS" tolerance="1e-6" iterations="50" noslip_iterations="0"
          gravity="0 0 -9.81"/>

  <asset>
    <mesh name="platform" file="platform.stl"/>
    <mesh name="tube" file="tube.stl"/>
    <mesh name="led" file="led.stl"/>
    <material name="brass" rgba="0.78 0.64 0.32 1" specular="0.6" shininess="0.6"/>
    <material name="pzt" rgba="0.22 0.22 0.24 1"/>
    <material name="ruby" rgba="0.75 0.05 0.15 1"/>
    <material name="led" rgba="1 0.2 0.1 1" emission="2"/>
  </asset>

  <default>
    <default class="miniman3">
      <default class="visual">
        <geom type="mesh" contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="collision">
        <!-- Priority 1: the foot's friction, solref and solimp are the ones used against the
             plate. The contact is a penalty spring-damper from the materials: solimp d = 0.001
             (constant) and solref in MuJoCo's stiffness/damping form, (-k_n A, -c_n A), with
             A = 1/kg the foot body's translational inverse weight (body_invweight0, computed by
             the compiler; stickslip_mj.model.contact_solref sets it for each preset).
             Reference: Hertz, ruby (E 400 GPa, nu 0.23) on float glass (70 GPa, 0.22), 1 mm
             ball under 98.1 mN: a = 8.37 um, k = 2 E* a = 1.049e6 N/m, in series with the
             tube's axial stiffness Y A / L = 4.29e6 N/m: k_n = 8.430e5 N/m.
             Reference: restitution 0.97 (glass and ceramic spheres, Foerster et al. 1994):
             zeta = 0.0097, c_n = 2 zeta sqrt(k_n m / 3) = 1.780 N s/m. -->
        <geom group="3" condim="3" priority="1" solref="-2.74168e10 -57901.1"
              solimp="0.001 0.001 0.001 0.5 2"/>
        <default class="foot">
          <!-- Reference: ruby ball, 1 mm diameter (standard precision ball).
               Estimate: ruby (Al2O3) on float glass, dry: mu = 0.15 (sapphire-on-glass
               tribology reports 0.1-0.2). -->
          <geom type="sphere" size="0.0005" material="ruby" friction="0.15 0 0"/>
        </default>
      </default>
      <default class="tube">
        <!-- Estimate: first bending mode of a PZT-5A tube, L = 12 mm, D = 1.5 mm, wall 0.2 mm,
             Y = 63 GPa: stiffness 3*Y*I/L^3 = 19320 N/m (I = 1.766e-13 m^4).
             Reference: mechanical quality factor Q_m = 75 (PZT-5A datasheets, 60-100): damping
             sqrt(k m_tip) / Q_m = 8.39517e-3 N*s/m, zeta = 1/(2 Q_m) = 0.0067 on the tip mode.
             Slide range is unlimited: the stroke is set by the drive voltage (+-11.1 um at
             150 V). -->
        <joint type="slide" stiffness="19319.6" damping="8.39517e-3" limited="false"/>
      </default>
      <default class="piezo">
        <!-- Estimate: gain k*g = 1.42768e-3 N/V, with free tip deflection
             g = 2*sqrt(2)*|d31|*L^2/(pi*D*h) = 7.390e-8 m/V (Reference: d31 = -1.71e-10 m/V,
             PZT-5A datasheet value). Reference: +-150 V rated drive of thin-wall tubes.
             Estimate: amplifier small-signal bandwidth 8 kHz, tau = 20 us (HV piezo amplifier
             into a 0.92 nF quarter electrode). -->
        <general gainprm="1.42768e-3" ctrlrange="-150 150" ctrllimited="true"
                 dyntype="filterexact" dynprm="2e-5"/>
      </default>
    </default>
  </default>

  <worldbody>
    <!-- Platform centre 15.5 mm above the plate: foot radius 0.5 mm + tube 12 mm + half the
         6 mm platform. -->
    <body name="platform" pos="0 0 0.0155" childclass="miniman3">
      <freejoint name="root"/>
      <!-- Estimate: 29.94 g platform (a 26 mm x 6 mm brass disc, 27 g, plus PCB, connectors and
           the tubes' own mass), so that with three 20.5 mg tips the robot weighs 30.0 g and fills
           a few cm^3 (Reference: the paper's platform description). Inertia of the disc. -->
      <inertial pos="0 0 0" mass="0.0299384" diaginertia="1.35471e-6 1.35471e-6 2.52980e-6"/>
      <geom name="platform_visual" class="visual" mesh="platform" material="brass"/>
      <site name="platform_center" pos="0 0 0.003" size="0.0005"/>
      <!-- Four LEDs on top for the CCD camera (Reference: the paper, Section V-A). The pattern
           is asymmetric (led3 closer to the centre) so that the heading is unambiguous. -->
      <geom name="led0" class="visual" mesh="led" material="led" pos="0.007 0 0.003"/>
      <geom name="led1" class="visual" mesh="led" material="led" pos="0 0.007 0.003"/>
      <geom name="led2" class="visual" mesh="led" material="led" pos="-0.007 0 0.003"/>
      <geom name="led3" class="visual" mesh="led" material="led" pos="0 -0.0035 0.003"/>
      <site name="led0" pos="0.007 0 0.0035" size="0.0003"/>
      <site name="led1" pos="0 0.007 0.0035" size="0.0003"/>
      <site name="led2" pos="-0.007 0 0.0035" size="0.0003"/>
      <site name="led3" pos="0 -0.0035 0.0035" size="0.0003"/>

      <!-- Estimate: legs on a 10 mm radius, 120 degrees apart, leg0 on +y. Each tube hangs from
           the platform's underside (z = -3 mm); its foot centre is 12 mm lower. -->
      <body name="leg0" pos="0 0.01 -0.003">
        <geom name="tube0" class="visual" mesh="tube" material="pzt" pos="0 0 -0.012"/>
        <body name="foot0" pos="0 0 -0.012">
          <!-- Estimate: modal tip mass = 0.2427 * tube mass (75.96 mg) + ruby ball (2.08 mg)
               = 20.52 mg; the rotary inertia of the tip is negligible. -->
          <inertial pos="0 0 0" mass="2.05203e-5" diaginertia="1e-12 1e-12 1e-12"/>
          <joint name="leg0_radial" class="tube" axis="0 1 0"/>
          <joint name="leg0_tangential" class="tube" axis="-1 0 0"/>
          <geom name="foot0" class="foot"/>
        </body>
      </body>
      <body name="leg1" pos="-0.00866025 -0.005 -0.003">
        <geom name="tube1" class="visual" mesh="tube" material="pzt" pos="0 0 -0.012"/>
        <body name="foot1" pos="0 0 -0.012">
          <inertial pos="0 0 0" mass="2.05203e-5" diaginertia="1e-12 1e-12 1e-12"/>
          <joint name="leg1_radial" class="tube" axis="-0.866025 -0.5 0"/>
          <joint name="leg1_tangential" class="tube" axis="0.5 -0.866025 0"/>
          <geom name="foot1" class="foot"/>
        </body>
      </body>
      <body name="leg2" pos="0.00866025 -0.005 -0.003">
        <geom name="tube2" class="visual" mesh="tube" material="pzt" pos="0 0 -0.012"/>
        <body name="foot2" pos="0 0 -0.012">
          <inertial pos="0 0 0" mass="2.05203e-5" diaginertia="1e-12 1e-12 1e-12"/>
          <joint name="leg2_radial" class="tube" axis="0.866025 -0.5 0"/>
          <joint name="leg2_tangential" class="tube" axis="0.5 0.866025 0"/>
          <geom name="foot2" class="foot"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <general name="leg0_radial" class="piezo" joint="leg0_radial"/>
    <general name="leg0_tangential" class="piezo" joint="leg0_tangential"/>
    <general name="leg1_radial" class="piezo" joint="leg1_radial"/>
    <general name="leg1_tangential" class="piezo" joint="leg1_tangential"/>
    <general name="leg2_radial" class="piezo" joint="leg2_radial"/>
    <general name="leg2_tangential" class="piezo" joint="leg2_tangential"/>
  </actuator>

  <sensor>
    <framepos name="platform_pos" objtype="site" objname="platform_center"/>
    <framequat name="platform_quat" objtype="site" objname="platform_center"/>
    <jointpos name="leg0_radial_pos" joint="leg0_radial"/>
    <jointpos name="leg0_tangential_pos" joint="leg0_tangential"/>
    <jointpos name="leg1_radial_pos" joint="leg1_radial"/>
    <jointpos name="leg1_tangential_pos" joint="leg1_tangential"/>
    <jointpos name="leg2_radial_pos" joint="leg2_radial"/>
    <jointpos name="leg2_tangential_pos" joint="leg2_tangential"/>
  </sensor>
</mujoco>
