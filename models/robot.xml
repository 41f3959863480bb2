<!--
  wmr: differential-drive wheeled mobile robot (robot only; models/scene.xml adds the world).

  Source of the physical numbers: the paper (Section 4.2):
    wheel radius r = 0.052 m, track 2R = 0.306 m (R = 0.153 m), mass m = 9 kg, yaw inertia I = 5 kg m^2.
  The paper gives no wheel mass, wheel width, COM offset d or caster geometry; those are ours (d = 0).
  Derivation of every number: models/README.md (mass budget table).

  Frame: the chassis frame origin is P, the axle midpoint, at wheel-axle height r above the floor;
  x forward, y left, z up. The right wheel is at y = -R, the left wheel at y = +R.
  Both wheel hinges have axis +y, so positive joint velocity of EITHER wheel rolls it forward (+x).

  MASS BUDGET (reduced inertias of the paper, wheel spin included, docs/design.md "Notation and the reduced model"):
    m_v = m_total + 2 J_w / r^2           = 9 kg
    m_w = I_P     + 2 J_w R^2 / r^2       = 5 kg m^2
  with m_wheel = 0.25 kg (our choice), wheel = solid cylinder radius r, width 0.025 m:
    J_w     = m_wheel r^2 / 2                         = 3.38e-4 kg m^2      (spin, about the axle)
    I_t     = m_wheel (3 r^2 + w^2) / 12               = 1.8202083e-4 kg m^2 (about a diameter)
    m_bogie = 0.1 kg (casters), Izz_bogie = m_bogie 0.12^2 = 1.44e-3 kg m^2
    m_chassis = 9 - 2 m_wheel - 2 J_w / r^2 - m_bogie  = 9 - 0.5 - 0.25 - 0.1 = 8.15 kg
    Izz_chassis = 5 - 2 (I_t + m_wheel R^2) - 2 J_w R^2 / r^2 - Izz_bogie = 4.980639208333 kg m^2
  I = 5 kg m^2 on 9 kg is physically large (a uniform disc of radius ~1.05 m); it is kept because
  the paper uses it. MuJoCo needs Ixx + Iyy >= Izz for each body: with a realistic pitch inertia
  Iyy = 0.1 the chassis gets Ixx = Izz.
  wmr.model.RobotSpec() reproduces these numbers exactly (tests/test_model.py checks it).
-->
<mujoco model="wmr">
  <compiler angle="radian" autolimits="true"/>

  <!-- timestep 1 ms = the 1 kHz control rate (docs/design.md "The paper's simulations"); 0.5 ms changed no measured
       slip or acceleration (models/README.md). implicitfast: stable with stiff contacts at no cost.
       Elliptic cone + impratio 10: friction regularized 10x harder than the normal direction.
       noslip_iterations stays 0: it removed none of the measured creep (which comes from the
       tyre contact time constant, see the tyre class) and costs ~30 % per step. -->
  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <default>
    <default class="wmr">
      <joint damping="0" armature="0" frictionloss="0"/>
      <default class="visual">
        <geom group="2" contype="0" conaffinity="0" density="0"/>
      </default>
      <default class="collision">
        <geom group="3" density="0"/>
        <!-- wheel tyre: a sphere of radius r (sphere-plane contact is analytic and smooth;
             cylinder contacts chatter). friction 1 = rubber on a dry floor; condim 3: no
             torsional/rolling friction (the reduced model has none). priority 1 > floor (0):
             the wheel's friction and condim govern wheel-floor contacts.
             solref 0.004 s (4 timesteps, MuJoCo's floor is 2): stiff tyre, static sink 9 um;
             cornering creep ~ v omega * 0.95 * 0.004 / 2 = 3.8 mm/s at v = 2 m/s, omega = 1 rad/s
             (19 mm/s with the default 0.02 s). -->
        <default class="tyre">
          <geom type="sphere" size="0.052" condim="3" friction="1 0 0" priority="1" solref="0.004 1"/>
        </default>
        <!-- casters: frictionless spheres (condim 1), highest priority (3) so that no floor,
             patch or ramp friction is ever applied to them: normal force only, no path bending.
             solref as the tyres (stiff); the bogie's spring provides the compliance. -->
        <default class="caster">
          <geom type="sphere" size="0.02" condim="1" friction="0 0 0" priority="3" solref="0.004 1"/>
        </default>
      </default>
    </default>
  </default>

  <worldbody>
    <!-- pos: P at axle height r = 0.052 m (paper 4.2) above the floor. -->
    <body name="chassis" pos="0 0 0.052" childclass="wmr">
      <freejoint name="root"/>
      <!-- chassis mass and inertia: mass budget above (COM exactly at P, d = 0). Izz closes the
           yaw budget; pitch Iyy = 0.1 kg m^2 (a 9 kg, 0.3 m robot has ~0.07): the robot must
           pitch onto a ramp; MuJoCo's Ixx + Iyy >= Izz then forces Ixx = Izz (roll). -->
      <inertial pos="0 0 0" mass="8.15" diaginertia="4.980639208333334 0.1 4.980639208333334"/>
      <site name="P" pos="0 0 0" size="0.01" rgba="1 0 0 1" group="1"/>
      <!-- body shell: 0.30 x 0.24 x 0.07 m box, bottom 0.027 m above the floor. -->
      <geom name="chassis_visual" class="visual" type="box" size="0.15 0.12 0.035" pos="0 0 0.01"
            rgba="0.25 0.45 0.75 1"/>
      <geom name="chassis_collision" class="collision" type="box" size="0.15 0.12 0.035" pos="0 0 0.01"/>
      <geom name="heading_marker" class="visual" type="box" size="0.03 0.02 0.005" pos="0.11 0 0.048"
            rgba="1 0.8 0.1 1"/>
      <!-- casters on a sprung bogie: two spheres, radius 0.02 m, 0.12 m ahead of / behind P, on
           one body that slides vertically (joint caster_suspension) against a soft spring
           (1000 N/m, 20 N s/m: ~critically damped for the 0.1 kg bogie). The bogie holds the
           chassis pitch rigidly (a slide joint transmits moments) but carries almost no weight
           (its own 0.1 kg): the wheels carry the robot, and four collinear supports do not
           high-centre the wheels in a valley (ramp foot): the spring gives 1 N per mm.
           Caster centre z = -(r - 0.02) = -0.032: they touch the floor with the wheels. -->
      <body name="caster_bogie" pos="0 0 0">
        <!-- 0.1 kg (our choice): two 0.05 kg point masses at x = +-0.12 m:
             Iyy = Izz = 0.1 * 0.12^2 = 1.44e-3, Ixx = Izz / 10 (small, > 0). -->
        <inertial pos="0 0 -0.032" mass="0.1" diaginertia="0.000144 0.00144 0.00144"/>
        <joint name="caster_suspension" type="slide" axis="0 0 1" range="-0.005 0.03"
               stiffness="1000" damping="20"/>
        <geom name="caster_front" class="caster" pos="0.12 0 -0.032"/>
        <geom name="caster_rear" class="caster" pos="-0.12 0 -0.032"/>
        <geom name="caster_front_visual" class="visual" type="sphere" size="0.02" pos="0.12 0 -0.032"
              rgba="0.2 0.2 0.2 1"/>
        <geom name="caster_rear_visual" class="visual" type="sphere" size="0.02" pos="-0.12 0 -0.032"
              rgba="0.2 0.2 0.2 1"/>
      </body>

      <!-- right wheel at y = -R = -0.153 m (paper 4.2: 2R = 0.306 m). -->
      <body name="wheel_right" pos="0 -0.153 0">
        <!-- solid cylinder, 0.25 kg (our choice), radius r, width 0.025 m, axis = body y:
             J_w = m r^2 / 2 = 3.38e-4, I_t = m (3 r^2 + w^2) / 12 = 1.8202083e-4 kg m^2. -->
        <inertial pos="0 0 0" mass="0.25" diaginertia="0.00018202083333333332 0.000338 0.00018202083333333332"/>
        <joint name="wheel_right" type="hinge" axis="0 1 0"/>
        <geom name="wheel_right_collision" class="tyre"/>
        <geom name="wheel_right_visual" class="visual" type="cylinder" size="0.052 0.0125" zaxis="0 1 0"
              rgba="0.15 0.15 0.15 1"/>
        <geom name="wheel_right_spoke" class="visual" type="box" size="0.045 0.013 0.006"
              rgba="0.9 0.9 0.9 1"/>
      </body>

      <!-- left wheel at y = +R = +0.153 m. -->
      <body name="wheel_left" pos="0 0.153 0">
        <inertial pos="0 0 0" mass="0.25" diaginertia="0.00018202083333333332 0.000338 0.00018202083333333332"/>
        <joint name="wheel_left" type="hinge" axis="0 1 0"/>
        <geom name="wheel_left_collision" class="tyre"/>
        <geom name="wheel_left_visual" class="visual" type="cylinder" size="0.052 0.0125" zaxis="0 1 0"
              rgba="0.15 0.15 0.15 1"/>
        <geom name="wheel_left_spoke" class="visual" type="box" size="0.045 0.013 0.006"
              rgba="0.9 0.9 0.9 1"/>
      </body>
    </body>
  </worldbody>

  <!-- ctrl[0] = tau_r, ctrl[1] = tau_l [N m] on the wheel axles (gear 1).
       Limit 1.5 N m per wheel = 2/3 of the traction limit mu N r = 1 * 42.4 N * 0.052 m = 2.2 N m
       (N: measured static wheel load; the casters carry only the bogie's weight; models/README.md), so a
       saturated motor still rolls without slipping, also while cornering at v omega = 2 m/s^2. -->
  <actuator>
    <motor name="right" joint="wheel_right" gear="1" ctrlrange="-1.5 1.5"/>
    <motor name="left" joint="wheel_left" gear="1" ctrlrange="-1.5 1.5"/>
  </actuator>

  <sensor>
    <jointpos name="wheel_right_pos" joint="wheel_right"/>
    <jointpos name="wheel_left_pos" joint="wheel_left"/>
    <jointvel name="wheel_right_vel" joint="wheel_right"/>
    <jointvel name="wheel_left_vel" joint="wheel_left"/>
    <velocimeter name="chassis_vel" site="P"/>
    <gyro name="chassis_gyro" site="P"/>
    <framepos name="chassis_pos" objtype="site" objname="P"/>
    <framequat name="chassis_quat" objtype="site" objname="P"/>
  </sensor>

  <keyframe>
    <!-- at rest on the floor at the origin, heading +x; z = r - 8.91e-6 m, the measured static
         sink of the tyres (wmr.model.STATIC_SINK), so there is no drop at t = 0. -->
    <key name="home" qpos="0 0 0.05199109 1 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
