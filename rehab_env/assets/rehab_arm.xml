<!--
  Two-link planar upper-limb rehabilitation robot with series-elastic joints and a
  person's hand attached at the handle (Zhang et al. 2024, Front. Bioeng. Biotechnol.
  11:1332689, sections 2.1 and 3.2). SI units throughout. Code reads every constant
  below back from the compiled model; nothing here is repeated in Python.

  Arm: horizontal tabletop plane (gravity along -z, normal to the plane of motion).
    link 1: m1 = 1 kg, l1 = 0.4 m, lc1 = 0.2 m, I1 = 0.25 kg m^2 (about its COM, z axis)
    link 2: m2 = 0.7 kg, l2 = 0.4 m, lc2 = 0.2 m, I2 = 0.1 kg m^2
  Each joint (Seenpin XGA, Table 1) is Spong's flexible joint, MuJoCo form (a) of
  DESIGN.md section 4: a motor-side hinge motor_i whose armature is the reflected
  rotor inertia N^2 J_m, and a child hinge defl_i on the same axis whose angle is the
  spring deflection (stiffness 170 N m/rad). Link angle q_i = motor_i + defl_i.
    N = 766.222, J_m = 1.0e-5 kg m^2 (assumed: mid-range of a frameless rotor of this
    size class, DESIGN.md section 4) -> armature = N^2 J_m = 5.8709 kg m^2.
    defl damping 1.0 N m s/rad: assumed elastomer loss, damping ratio ~0.05 of the
    2.7 Hz link-side mode.
  Motor PD: an integrated-velocity position servo per joint (general actuator with
  integrator dynamics). ctrl is the set-point speed, clamped by ctrlrange to the XGA
  output speed limit 28.5 RPM = 2.9845 rad/s; the set-point (act) is tracked by
  kp = 23178 N m/rad, kv = 737.8 N m s/rad (critically damped 10 Hz loop on the
  armature) with output torque clamped to +-19 N m (forcerange).
  Person: body "hand" with slide joints hand_x, hand_y (world frame, qpos = hand
  position x in m); its mass is M_h. The person's spring-damper of eq. (5),
  K_h (x_h - x) - B_h x' + f_effort, is three actuators per axis whose controls carry
  the person's parameters, so they can change every control step without editing the
  model (and a batch of arms can share one model in mujoco.rollout):
    hand_stiffness_*  affine gain -length:    force = -ctrl x,   ctrl = K_h (N/m)
    hand_damping_*    affine gain -velocity:  force = -ctrl x',  ctrl = B_h (N s/m)
    hand_force_*      motor:                  force = ctrl,      ctrl = (K_h x_h + f)_* (N)
  A full symmetric 2x2 stiffness K = [[a, b], [b, d]] (and damping B likewise) adds the
  fixed tendon hand_xy (length x + y, coefficient 1 on each slide) with two actuators:
    hand_stiffness_xy affine gain -length:    force = -ctrl (x + y) on both slides
    hand_damping_xy   affine gain -velocity:  force = -ctrl (x' + y') on both slides
  with controls k_x = a - b, k_y = d - b, k_xy = b, so the force on x is
  -(a - b) x - b (x + y) = -a x - b y (and -b x - d y on y); the force controls carry the
  vector K x_h + f. The axis controls may be negative where |b| > a: only the sum is K.
  A diagonal person has k_xy = b_xy = 0 and feels exactly what it felt before the tendon.
  implicitfast (or implicit) integrates the damping terms implicitly: their velocity
  derivative (-B_h, the tendon's -b_xy J^T J included: MuJoCo's mjd_actuator_vel adds
  every actuator whose gain or bias depends on velocity to qDeriv) enters the implicit
  step, as a joint damping does. Under the explicit Euler or RK4 integrators it is
  explicit (a joint damping would stay implicit), so keep an implicit integrator for very
  large B_h dt / M_h. The hand grips the
  handle through a stiff connect equality (5 ms time constant).
  Solver warm start is disabled: the state is then exactly mjSTATE_FULLPHYSICS, so a
  saved state, mujoco.rollout and mj_step give the same numbers bit for bit (the
  Newton solver converges in one iteration either way). Auto-reset is disabled: a
  diverging simulation is not silently put back at qpos0 but turns the sensors
  non-finite, which the environment reports as a terminated episode.
  Handle: a 0.1 kg body carrying the 6-axis force/torque site (SRI M3714A).
-->
<mujoco model="rehab_arm">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81">
    <flag contact="disable" warmstart="disable" autoreset="disable"/>
  </option>

  <default>
    <geom contype="0" conaffinity="0" density="0"/>
    <default class="motor">
      <joint type="hinge" axis="0 0 1" armature="5.8709" damping="0"/>
    </default>
    <default class="spring">
      <joint type="hinge" axis="0 0 1" stiffness="170" springref="0" damping="1.0"/>
    </default>
    <default class="servo">
      <general dyntype="integrator" gaintype="fixed" biastype="affine"
               gainprm="23178" biasprm="0 -23178 -737.8"
               ctrlrange="-2.9845 2.9845" forcerange="-19 19"/>
    </default>
  </default>

  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".85 .85 .85" rgb2=".75 .75 .75"
             width="256" height="256"/>
    <material name="table" texture="grid" texrepeat="8 8"/>
  </asset>

  <worldbody>
    <light pos="0 0 2" dir="0 0 -1"/>
    <camera name="top" pos="0.35 0 1.3" xyaxes="1 0 0 0 1 0"/>
    <geom name="table" type="plane" size="0.9 0.9 0.01" pos="0.3 0 -0.05" material="table"/>
    <geom name="base" type="cylinder" size="0.05 0.03" rgba=".3 .3 .3 1"/>

    <body name="motor1">
      <joint name="motor_1" class="motor"/>
      <inertial pos="0 0 0" mass="0.001" diaginertia="1e-6 1e-6 1e-6"/>
      <body name="link1">
        <joint name="defl_1" class="spring"/>
        <inertial pos="0.2 0 0" mass="1.0" diaginertia="0.001 0.25 0.25"/>
        <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.02" rgba=".2 .4 .8 1"/>
        <body name="motor2" pos="0.4 0 0">
          <joint name="motor_2" class="motor"/>
          <inertial pos="0 0 0" mass="0.001" diaginertia="1e-6 1e-6 1e-6"/>
          <geom type="cylinder" size="0.035 0.03" rgba=".3 .3 .3 1"/>
          <body name="link2">
            <joint name="defl_2" class="spring"/>
            <inertial pos="0.2 0 0" mass="0.7" diaginertia="0.001 0.1 0.1"/>
            <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.018" rgba=".2 .6 .9 1"/>
            <body name="handle" pos="0.4 0 0">
              <inertial pos="0 0 0" mass="0.1" diaginertia="1e-5 1e-5 1e-5"/>
              <geom type="cylinder" size="0.02 0.05" rgba=".9 .5 .1 1"/>
              <site name="handle" pos="0 0 0" size="0.01"/>
            </body>
          </body>
        </body>
      </body>
    </body>

    <body name="hand">
      <joint name="hand_x" type="slide" axis="1 0 0"/>
      <joint name="hand_y" type="slide" axis="0 1 0"/>
      <inertial pos="0 0 0" mass="1.5" diaginertia="1e-3 1e-3 1e-3"/>
      <geom type="sphere" size="0.035" rgba=".95 .75 .6 .6"/>
      <site name="hand" pos="0 0 0" size="0.01"/>
    </body>
  </worldbody>

  <tendon>
    <fixed name="hand_xy">
      <joint joint="hand_x" coef="1"/>
      <joint joint="hand_y" coef="1"/>
    </fixed>
  </tendon>

  <equality>
    <connect name="grip" site1="hand" site2="handle" solref="0.005 1"/>
  </equality>

  <actuator>
    <general name="servo_1" class="servo" joint="motor_1"/>
    <general name="servo_2" class="servo" joint="motor_2"/>
    <general name="hand_stiffness_x" joint="hand_x" gaintype="affine" gainprm="0 -1 0"/>
    <general name="hand_stiffness_y" joint="hand_y" gaintype="affine" gainprm="0 -1 0"/>
    <general name="hand_damping_x" joint="hand_x" gaintype="affine" gainprm="0 0 -1"/>
    <general name="hand_damping_y" joint="hand_y" gaintype="affine" gainprm="0 0 -1"/>
    <motor name="hand_force_x" joint="hand_x"/>
    <motor name="hand_force_y" joint="hand_y"/>
    <general name="hand_stiffness_xy" tendon="hand_xy" gaintype="affine" gainprm="0 -1 0"/>
    <general name="hand_damping_xy" tendon="hand_xy" gaintype="affine" gainprm="0 0 -1"/>
  </actuator>

  <sensor>
    <jointpos name="motor_1_pos" joint="motor_1"/>
    <jointpos name="motor_2_pos" joint="motor_2"/>
    <jointpos name="defl_1_pos" joint="defl_1"/>
    <jointpos name="defl_2_pos" joint="defl_2"/>
    <jointvel name="motor_1_vel" joint="motor_1"/>
    <jointvel name="motor_2_vel" joint="motor_2"/>
    <jointvel name="defl_1_vel" joint="defl_1"/>
    <jointvel name="defl_2_vel" joint="defl_2"/>
    <force name="ft_force" site="handle"/>
    <torque name="ft_torque" site="handle"/>
    <framepos name="handle_pos" objtype="site" objname="handle"/>
    <framelinvel name="handle_vel" objtype="site" objname="handle"/>
    <framexaxis name="handle_xaxis" objtype="site" objname="handle"/>
    <frameyaxis name="handle_yaxis" objtype="site" objname="handle"/>
    <framezaxis name="handle_zaxis" objtype="site" objname="handle"/>
    <actuatorfrc name="servo_1_frc" actuator="servo_1"/>
    <actuatorfrc name="servo_2_frc" actuator="servo_2"/>
  </sensor>
</mujoco>
