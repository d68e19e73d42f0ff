<!--
  A tiny arm of your own, for armik: what an MJCF model needs (see the README, "Bring your own model").

    armik reach --arm examples/my_arm.xml --site fingertip --target 0.3 0.2 0.9
    python -c "import armik; print(armik.Arm.load('examples/my_arm.xml', site='fingertip'))"

  - hinge (or slide) joints on the chain from the world to the endpoint site: armik moves those
    (or the ones you name with joints=[...]); ranges in degrees (compiler angle="degree", MuJoCo's
    default) turn the joint limits on, and the IK keeps every posture inside them;
  - a site at the endpoint (here "fingertip"); armik's default name is "hand";
  - masses (geoms with a density, or <inertial>) and one motor per joint, only for simulate_reach;
  - a keyframe "home" (optional): the start posture; without it, qpos0.
  Units: m, kg, s. World frame as armik's: x forward, y left, z up.
-->
<mujoco model="my_arm">
  <compiler angle="degree"/>
  <option timestep="0.002"/>
  <default>
    <joint type="hinge" damping="0.5" armature="0.01"/>
    <geom type="capsule" density="1000" rgba="0.8 0.6 0.5 1" contype="0" conaffinity="0"/>
    <motor ctrlrange="-40 40" ctrllimited="true"/>
  </default>
  <worldbody>
    <body name="upper_arm" pos="0 0 1.2">
      <joint name="shoulder_flexion" axis="0 -1 0" range="-30 160"/>
      <joint name="shoulder_abduction" axis="1 0 0" range="-20 120"/>
      <geom name="upper_arm" fromto="0 0 0 0 0 -0.3" size="0.04"/>
      <body name="forearm" pos="0 0 -0.3">
        <joint name="elbow_flexion" axis="0 -1 0" range="0 145"/>
        <geom name="forearm" fromto="0 0 0 0 0 -0.28" size="0.03"/>
        <site name="fingertip" pos="0 0 -0.28" size="0.01"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="shoulder_flexion" joint="shoulder_flexion"/>
    <motor name="shoulder_abduction" joint="shoulder_abduction"/>
    <motor name="elbow_flexion" joint="elbow_flexion"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0.70 0.17 1.05"/>  <!-- radians: qpos is always in radians (40°, 10°, 60°) -->
  </keyframe>
</mujoco>
