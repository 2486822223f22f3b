<!-- A small five-joint articulated arm (base yaw, shoulder, elbow, wrist pitch, wrist roll),
     standing in for "a user's own MJCF arm" in the tests: position actuators on every joint, a
     tool site "tcp" whose z axis points out of the hand. Written for rearrange's tests. -->
<mujoco model="arm5">
  <compiler angle="degree"/>
  <default>
    <joint damping="2" armature="0.05"/>
    <geom contype="0" conaffinity="0" rgba="0.35 0.55 0.85 1"/>
  </default>
  <worldbody>
    <body name="base" pos="0 0 0">
      <geom type="cylinder" size="0.05 0.05" pos="0 0 0.05" mass="2"/>
      <body name="turret" pos="0 0 0.1" gravcomp="1">
        <joint name="yaw" axis="0 0 1" range="-170 170"/>
        <geom type="cylinder" size="0.04 0.03" mass="0.5"/>
        <body name="upper" pos="0 0 0.04" gravcomp="1">
          <joint name="shoulder" axis="0 1 0" range="-120 120"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.02" mass="0.6"/>
          <body name="fore" pos="0 0 0.3" gravcomp="1">
            <joint name="elbow" axis="0 1 0" range="-160 160"/>
            <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.016" mass="0.4"/>
            <body name="wrist" pos="0 0 0.3" gravcomp="1">
              <joint name="pitch" axis="0 1 0" range="-160 160" damping="0.5" armature="0.01"/>
              <geom type="capsule" fromto="0 0 0 0 0 0.04" size="0.012" mass="0.1"/>
              <body name="hand" pos="0 0 0.04" gravcomp="1">
                <joint name="roll" axis="0 0 1" range="-400 400" damping="0.05" armature="0.002"/>
                <geom type="cylinder" size="0.01 0.02" pos="0 0 0.02" mass="0.05"/>
                <site name="tcp" pos="0 0 0.05"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position joint="yaw" kp="3000" kv="120"/>
    <position joint="shoulder" kp="3000" kv="120"/>
    <position joint="elbow" kp="2000" kv="80"/>
    <position joint="pitch" kp="300" kv="8"/>
    <position joint="roll" kp="20" kv="0.6"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 0.6 1.6 0.94 0"/>
  </keyframe>
</mujoco>
