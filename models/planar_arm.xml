<!--
  armik planar arm: a human shoulder-elbow-wrist arm moving in the horizontal plane, supported
  like a KINARM-style manipulandum (gravity acts along -z and does no work on these joints).

  Subject: 1.75 m, 75 kg adult male. The segments are the 3D human arm's (models/human_arm.xml),
  from de Leva, P. (1996), J. Biomech. 29:1223-1230 (Table 1 lengths / stature 1741 mm, Table 4
  masses, centres of mass and radii of gyration; see armik/anthropometry.py):
    upper arm  SJC-EJC   L = 281.7/1741 H = 0.283156 m, m = 0.0271 M = 2.0325 kg, COM 0.5772 L
    forearm    EJC-WJC   L = 268.9/1741 H = 0.270290 m, m = 0.0162 M = 1.2150 kg, COM 0.4574 L
    hand       WJC-DAC3  L = 187.9/1741 H = 0.188880 m (wrist to the tip of the middle finger;
               the length derived from de Leva's two hand rows), m = 0.0061 M = 0.4575 kg,
               COM 0.3624 L (68 mm from the wrist)
  I = m (Rg L)^2 about the COM; about the vertical (joint) axis the transverse Rg (0.269, 0.265,
  0.235 L): each segment turns about its medio-lateral axis in this plane.
  Joint ranges (degrees) from AAOS normative values (Norkin & White, Table A.1) and clinical
  horizontal ranges: shoulder -45..135 (horizontal abduction/adduction, 0 = arm pointing
  laterally), elbow 0..150 (flexion), wrist -70..80 (extension/flexion, forearm neutral).

  Frame: shoulder at the origin, x lateral, y anterior, z up. q = 0: arm stretched along +x.
  Endpoint site "hand" at the fingertip. The same model is built by armik.models.build_planar()
  (a test holds the two equal); Arm.load("planar", height=..., mass=..., sex=...) scales it.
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
      <inertial pos="0.163437777 0 0" mass="2.0325" diaginertia="0.00406815 0.01323648 0.011791997"/>
      <joint name="shoulder" range="-45 135"/>
      <geom fromto="0 0 0 0.28315623205 0 0" size="0.033978748"/>
      <body name="forearm" pos="0.28315623205 0 0">
        <inertial pos="0.123630675 0 0" mass="1.215" diaginertia="0.001299592 0.00676168 0.006233446"/>
        <joint name="elbow" range="0 150"/>
        <geom fromto="0 0 0 0.27029006318 0 0" size="0.032434808"/>
        <body name="hand" pos="0.27029006318 0 0">
          <inertial pos="0.068450029 0 0" mass="0.4575" diaginertia="0.000552583 0.001353776 0.000901359"/>
          <joint name="wrist" range="-70 80"/>
          <geom fromto="0 0 0 0.18887977020 0 0" size="0.022665572"/>
          <site name="hand" pos="0.18887977020 0 0" size="0.01"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <!-- torque motors, ctrl in N m; the simulation chooses the control law. Limits: the subject's
         strength (armik/anthropometry.py STRENGTH_NM): horizontal abduction 94.7 / adduction 128.5 (Millard's
         Gymnast set in RBDL), elbow
         extension 41.9 / flexion 49.9 (untrained men), wrist extension 7.1 / flexion 12.2 (Delp et al. 1996) -->
    <motor name="shoulder" joint="shoulder" ctrlrange="-94.6839 128.496" ctrllimited="true" forcerange="-94.6839 128.496" forcelimited="true"/>
    <motor name="elbow" joint="elbow" ctrlrange="-41.9327731092437 49.9" ctrllimited="true" forcerange="-41.9327731092437 49.9" forcelimited="true"/>
    <motor name="wrist" joint="wrist" ctrlrange="-7.1 12.2" ctrllimited="true" forcerange="-7.1 12.2" forcelimited="true"/>
  </actuator>
  <keyframe>
    <!-- home: shoulder 30 deg, elbow 90 deg, wrist 0 (radians in qpos) -->
    <key name="home" qpos="0.5235987755982988 1.5707963267948966 0"/>
  </keyframe>
</mujoco>
