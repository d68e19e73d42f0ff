<!--
  armik planar arm: a human shoulder-elbow-wrist arm moving in the horizontal plane, supported
  like a KINARM-style manipulandum (gravity acts along -z and does no work on these joints).

  Subject: 1.75 m, 75 kg adult. Segment lengths, masses, centres of mass and radii of gyration
  from Winter, D. A. (2009), Biomechanics and Motor Control of Human Movement, 4th ed., Table 4.1
  (after Dempster 1955) and Fig. 4.1 (after Drillis & Contini 1966):
    upper arm  L = 0.186 H = 0.3255 m, m = 0.028 M = 2.100 kg, COM 0.436 L, Rg 0.322 L
    forearm    L = 0.146 H = 0.2555 m, m = 0.016 M = 1.200 kg, COM 0.430 L, Rg 0.303 L
    hand       L = 0.108 H = 0.1890 m (wrist to fingertip), m = 0.006 M = 0.450 kg,
               COM 0.506 and Rg 0.297 of the wrist-knuckle length (taken as 0.5 of L)
  I = m (Rg L)^2 about the COM; the longitudinal moment (not in the table) is 0.3 Rg.
  Joint ranges (degrees) from AAOS normative values (Norkin & White, Table A.1) and clinical
  horizontal ranges: shoulder -45..135 (horizontal abduction/adduction, 0 = arm pointing
  laterally), elbow 0..150 (flexion), wrist -70..80 (extension/flexion, forearm neutral).

  Frame: shoulder at the origin, x lateral, y anterior, z up. q = 0: arm stretched along +x.
  Endpoint site "hand" at the fingertip. The same model is built by armik.models.build_planar()
  (a test holds the two equal); Arm.load("planar", height=..., mass=...) scales it.
-->
<mujoco model="planar_arm">
  <compiler angle="degree" inertiafromgeom="false"/>
  <option timestep="0.002"/>
  <default>
    <joint type="hinge" axis="0 0 1" damping="0.05" limited="true"/>
    <geom type="capsule" contype="0" conaffinity="0" rgba="0.85 0.7 0.6 1" mass="0"/>
  </default>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <body name="upper_arm" pos="0 0 0">
      <inertial pos="0.141918 0 0" mass="2.1" diaginertia="0.00207623 0.0230692 0.0230692"/>
      <joint name="shoulder" range="-45 135"/>
      <geom fromto="0 0 0 0.3255 0 0" size="0.039060"/>
      <body name="forearm" pos="0.3255 0 0">
        <inertial pos="0.109865 0 0" mass="1.2" diaginertia="0.000647278 0.00719198 0.00719198"/>
        <joint name="elbow" range="0 150"/>
        <geom fromto="0 0 0 0.2555 0 0" size="0.030660"/>
        <body name="hand" pos="0.2555 0 0">
          <inertial pos="0.047817 0 0" mass="0.45" diaginertia="3.19030e-05 0.000354478 0.000354478"/>
          <joint name="wrist" range="-70 80"/>
          <geom fromto="0 0 0 0.189 0 0" size="0.022680"/>
          <site name="hand" pos="0.189 0 0" size="0.01"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <!-- torque motors, ctrl in N m; the simulation chooses the control law. Limits of the order
         of adult isometric strength (horizontal shoulder flexion 60-90, elbow 60-70, wrist 10-20) -->
    <motor name="shoulder" joint="shoulder" ctrlrange="-80 80" ctrllimited="true"/>
    <motor name="elbow" joint="elbow" ctrlrange="-60 60" ctrllimited="true"/>
    <motor name="wrist" joint="wrist" ctrlrange="-20 20" ctrllimited="true"/>
  </actuator>
  <keyframe>
    <!-- home: shoulder 30 deg, elbow 90 deg, wrist 0 (radians in qpos) -->
    <key name="home" qpos="0.5235987755982988 1.5707963267948966 0"/>
  </keyframe>
</mujoco>
