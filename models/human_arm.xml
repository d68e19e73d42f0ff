<!--
  armik human arm: a 7-DoF right arm on a fixed torso, for 3D reaching.

  Subject: 1.75 m, 75 kg adult male. armik.models.build_human() builds the same model (a test
  holds the two equal); Arm.load("human", height=, mass=, sex=, side=) builds other subjects.

  Segments, between joint centres, from de Leva, P. (1996), J. Biomech. 29:1223-1230: lengths
  are Table 1 mean lengths over mean stature (male 1741 mm), masses, centres of mass (COM, from
  the proximal joint) and radii of gyration (Rg) from Table 4 (adjusted Zatsiorsky-Seluyanov):
    upper arm  SJC-EJC   L = 281.7/1741 H = 0.28316 m  m = 0.0271 M = 2.0325 kg  COM 0.5772 L
               Rg sagittal / transverse / longitudinal 0.285 / 0.269 / 0.158 L
    forearm    EJC-WJC   L = 268.9/1741 H = 0.27029 m  m = 0.0162 M = 1.2150 kg  COM 0.4574 L
               Rg 0.276 / 0.265 / 0.121 L
    hand       WJC-DAC3  L = 187.9/1741 H = 0.18888 m  m = 0.0061 M = 0.4575 kg  COM 0.3624 L
               Rg 0.288 / 0.235 / 0.184 L (Table 4's fingertip row; the length derived from
               the knuckle row's, whose COM lies at the same place: 0.79 x 86.2 / 0.3624 mm)
  Principal moments I = m (Rg L)^2 about the COM, written as <inertial> (inertiafromgeom is off;
  the geoms are for looks only). Sagittal = about the antero-posterior axis, transverse = about
  the medio-lateral axis, both in the anatomical pose. The upper arm's body axes are anatomical
  (diaginertia = sag, trans, long); forearm and hand are in neutral at q = 0, turned 90 deg about
  their long axis from the anatomical (supinated) pose, so their diaginertia is (trans, sag, long).
  Total arm mass 0.0494 M = 3.705 kg.

  Shoulder: the glenohumeral centre (SJC) at y = -0.259 H / 2 (half the biacromial width) and at
  z = 0.630 H + L_upper_arm = 1.3857 m, i.e. one upper-arm length above the elbow height of the
  hanging arm, 0.630 H; it is 4.6 cm below the acromion (0.818 H). Landmark heights and widths:
  Winter, D. A. (2009), Biomechanics and Motor Control of Human Movement, 4th ed., Fig. 4.1 (after
  Drillis & Contini 1966). The torso, neck and head are fixed shapes for context (no joints, no
  mass); their sizes are for looks only.

  Frame (MuJoCo): x forward, y left, z up; origin on the floor under the mid-point between the
  shoulders. q = 0: arm hanging at the side, elbow straight, forearm in neutral (thumb forward,
  palm facing the thigh), wrist straight.

  Joints: the ISB shoulder sequence Y-X-Y (Wu et al. 2005, J. Biomech. 38:981), then the elbow,
  forearm and wrist (ISB Z-X-Y for the wrist), all hinges, names after MoBL-ARMS where possible:
    shoulder_elv_plane  about z (thorax vertical)        0 = abduction plane, 90 = flexion plane
    shoulder_elevation  about -x, turned by the plane    + = arm raised away from the side
    shoulder_rotation   about the humerus long axis z    + = internal rotation
    elbow_flexion       about -y (humeral medio-lateral) + = flexion
    forearm_pronation   about the forearm long axis z    + = pronation, 0 = neutral
    wrist_flexion       about x (in neutral)             + = flexion (toward the palm)
    wrist_deviation     about y (palm normal, in neutral, turned by the flexion)   + = ulnar
  Why ISB Y-X-Y and not flexion/abduction/rotation: it is the ISB recommendation and the
  convention of MoBL-ARMS, MyoArm and User-in-the-Box, so angles compare with the literature; the
  plane of elevation and the elevation are the two numbers clinicians read off a reaching arm;
  and a flexion-abduction-rotation (Cardan) sequence is singular too (at 90 deg of its middle
  angle, a posture inside the reaching workspace). Y-X-Y is singular at elevation 0 (arm hanging,
  plane and rotation axes coincide), the edge of the range, which home avoids.
  Ranges (degrees), AAOS normative values (Norkin & White, Measurement of Joint Motion, Table A.1)
  mapped onto this sequence; the plane-of-elevation range is MoBL-ARMS's (as in User-in-the-Box),
  since AAOS has none. The limits are independent: the coupling of elevation to plane (e.g. AAOS
  extension 60 deg at plane -90) is not modelled.

  Endpoint site "hand": at the tip of the middle finger (DAC3), the distal end of de Leva's
  fingertip hand segment, as on the planar arm. max_reach = upper arm + forearm + hand = 0.742 m.

  Actuators: one torque motor per joint, named like the joint, ctrl = torque in N m, limited to
  the subject's strength per direction (armik/anthropometry.py STRENGTH_NM and its sources:
  wrist Delp et al. 1996; shoulder elevation 89.9 up, 48.0 down; rotation 39.6 external, 54.6
  internal; elbow 41.9 extension, 49.9 flexion; forearm 16.2 supination, 13.1 pronation; the plane
  of elevation 94.7 horizontal abduction, 128.5 adduction, Millard's Gymnast set in RBDL).
  Joint damping (N m s/rad) and armature (kg m^2) are numerical aids for a calm simulation;
  armik reports their torques apart from the rigid-body torques. Contacts: the forearm and hand
  geoms (contype 2) collide with the torso geoms (conaffinity 2), nothing else collides.
  Keyframe "home": plane 70, elevation 50, rotation -10, elbow 90, pronation 0, wrist 0 0 (deg):
  hand in front of the lower chest, thumb up, away from the Y-X-Y singularity.
-->
<mujoco model="human_arm">
  <compiler angle="degree" inertiafromgeom="false"/>
  <option timestep="0.002"/>
  <default>
    <joint type="hinge" limited="true"/>
    <geom contype="0" conaffinity="0" group="1" rgba="0.87 0.72 0.6 1"/>
    <default class="body">
      <geom conaffinity="2"/>
      <default class="shirt">
        <geom rgba="0.35 0.45 0.6 1"/>
      </default>
    </default>
    <default class="limb">
      <geom contype="2"/>
    </default>
  </default>
  <worldbody>
    <light pos="1.5 -1 3" dir="-0.5 0.35 -1"/>
    <body name="torso">
      <geom name="chest" class="shirt" type="ellipsoid" pos="-0.01 0 1.2315" size="0.105 0.165 0.25"/>
      <geom name="abdomen" class="shirt" type="ellipsoid" pos="-0.01 0 1.0275" size="0.095 0.1504125 0.16"/>
      <geom name="shoulders" class="shirt" type="capsule" fromto="-0.01 -0.166625 1.3815 -0.01 0.166625 1.3815" size="0.055"/>
      <geom name="neck" class="body" type="capsule" fromto="-0.01 0 1.4015 -0.01 0 1.5425" size="0.05"/>
      <geom name="head" class="body" type="ellipsoid" pos="0 0 1.63625" size="0.1 0.078 0.11375"/>
      <geom name="nose" class="body" type="sphere" pos="0.1 0 1.62625" size="0.018"/>
      <body name="upper_arm" pos="0 -0.226625 1.3856562">
        <inertial pos="0 0 -0.1634378" mass="2.0325" diaginertia="0.01323648 0.01179200 0.00406815"/>
        <joint name="shoulder_elv_plane" axis="0 0 1" range="-90 130" damping="0.5" armature="0.01"/>
        <joint name="shoulder_elevation" axis="-1 0 0" range="0 180" damping="0.5" armature="0.01"/>
        <joint name="shoulder_rotation" axis="0 0 1" range="-220 160" damping="0.5" armature="0.01"/>
        <geom name="upper_arm" type="capsule" fromto="0 0 0 0 0 -0.2831562" size="0.048"/>
        <body name="forearm" pos="0 0 -0.2831562">
          <inertial pos="0 0 -0.1236307" mass="1.215" diaginertia="0.00623345 0.00676168 0.00129959"/>
          <joint name="elbow_flexion" axis="0 -1 0" range="0 150" damping="0.3" armature="0.01"/>
          <joint name="forearm_pronation" axis="0 0 1" range="-80 80" damping="0.1" armature="0.001"/>
          <geom name="forearm" class="limb" type="capsule" fromto="0 0 0 0 0 -0.2702901" size="0.032"/>
          <geom name="forearm_muscle" class="limb" type="ellipsoid" pos="0 0 -0.0810870" size="0.042 0.04 0.1"/>
          <body name="hand" pos="0 0 -0.2702901">
            <inertial pos="0 0 -0.0684500" mass="0.4575" diaginertia="0.000901359 0.00135378 0.000552583"/>
            <joint name="wrist_flexion" axis="1 0 0" range="-70 80" damping="0.1" armature="0.001"/>
            <joint name="wrist_deviation" axis="0 1 0" range="-20 30" damping="0.1" armature="0.001"/>
            <!-- palm facing +y (the body), thumb and index on the +x side; fingers for looks -->
            <!-- the middle finger's capsule ends at the fingertip site; the others in proportion -->
            <geom name="palm" class="limb" type="ellipsoid" pos="0 0 -0.0476551" size="0.04 0.014 0.0519874"/>
            <geom name="finger2" class="limb" type="capsule" fromto="0.024 0 -0.0916456 0.024 0 -0.1697317" size="0.0085"/>
            <geom name="finger3" class="limb" type="capsule" fromto="0.008 0 -0.0916456 0.008 0 -0.1803798" size="0.0085"/>
            <geom name="finger4" class="limb" type="capsule" fromto="-0.008 0 -0.0916456 -0.008 0 -0.1732810" size="0.0085"/>
            <geom name="finger5" class="limb" type="capsule" fromto="-0.023 0 -0.0916456 -0.023 0 -0.1564215" size="0.0085"/>
            <geom name="thumb" class="limb" type="capsule" fromto="0.03 0.006 -0.015 0.058 0.022 -0.07" size="0.01"/>
            <site name="hand" pos="0 0 -0.1888798" size="0.012" rgba="0.9 0.2 0.2 1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <!-- torque motors, ctrl in N m, limited to the subject's strength (negative, positive direction) -->
    <motor name="shoulder_elv_plane" joint="shoulder_elv_plane" ctrlrange="-94.6839 128.496" forcerange="-94.6839 128.496"/>
    <motor name="shoulder_elevation" joint="shoulder_elevation" ctrlrange="-48 89.9" forcerange="-48 89.9"/>
    <motor name="shoulder_rotation" joint="shoulder_rotation" ctrlrange="-39.6 54.6" forcerange="-39.6 54.6"/>
    <motor name="elbow_flexion" joint="elbow_flexion" ctrlrange="-41.9327731092437 49.9" forcerange="-41.9327731092437 49.9"/>
    <motor name="forearm_pronation" joint="forearm_pronation" ctrlrange="-16.2 13.1" forcerange="-16.2 13.1"/>
    <motor name="wrist_flexion" joint="wrist_flexion" ctrlrange="-7.1 12.2" forcerange="-7.1 12.2"/>
    <motor name="wrist_deviation" joint="wrist_deviation" ctrlrange="-11 9.5" forcerange="-11 9.5"/>
  </actuator>
  <!-- Posture constraints (armik.constraints): the shoulder's coupled ranges (rad; data = offset,
       planes of elevation, lows, highs; anthropometry.SHOULDER_TWIST_DEG and SHOULDER_ELEVATION_DEG)
       and the torso and head geoms the arm keeps armik_body_margin (m) away from. -->
  <custom>
    <numeric name="armik_range:shoulder_elevation:shoulder_elv_plane" data="0.0 -1.5707963267948966 -1.3962634015954636 -1.2217304763960306 -1.1344640137963142 -1.0821041362364843 -1.0471975511965976 0.0 2.2689280275926285 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 1.0471975511965976 1.075122819228507 1.1728612573401895 1.2723450247038663 1.3753194505715316 1.5707963267948966 3.141592653589793 3.141592653589793"/>
    <numeric name="armik_range:shoulder_rotation:shoulder_elv_plane" data="1.0 -1.5707963267948966 0.0 0.7853981633974483 1.5707963267948966 2.2689280275926285 -1.5707963267948966 -1.5707963267948966 -1.5707963267948966 -1.5707963267948966 -1.5707963267948966 1.2217304763960306 1.2217304763960306 1.2217304763960306 1.2217304763960306 1.2217304763960306"/>
    <numeric name="armik_body_margin" data="0.01"/>
    <text name="armik_body" data="chest abdomen shoulders neck head nose"/>
  </custom>

  <keyframe>
    <!-- home: plane 70, elevation 50, rotation -10, elbow 90, pronation 0, wrist 0 0 (deg) -->
    <key name="home" qpos="1.2217304763960306 0.8726646259971648 -0.17453292519943295 1.5707963267948966 0 0 0"/>
  </keyframe>
</mujoco>
