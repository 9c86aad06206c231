<!-- A planar two-link arm that reaches for a target (written for this package as the "bring your own robot"
     example: no built-in task uses it). Two hinges, two motors, a fingertip site and a fixed target site; the
     sensors are there to show that a declared reward may read them. -->
<mujoco model="reacher">
  <compiler angle="radian"/>
  <option timestep="0.01" integrator="Euler" gravity="0 0 0">
    <flag contact="disable"/>
  </option>
  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".1 .2 .3" rgb2=".2 .3 .4" width="300" height="300"/>
    <material name="grid" texture="grid" texrepeat="4 4" reflectance=".1"/>
    <material name="arm" rgba=".7 .5 .3 1"/>
    <material name="target" rgba=".9 .2 .2 1"/>
  </asset>
  <default>
    <joint type="hinge" axis="0 0 1" damping="0.02"/>
    <geom type="capsule" size="0.012" material="arm" density="500"/>
    <motor gear="0.05" ctrllimited="true" ctrlrange="-1 1"/>
  </default>
  <worldbody>
    <light name="light" pos="0 0 2"/>
    <camera name="top" pos="0 0 0.75" quat="1 0 0 0"/>
    <geom name="floor" type="plane" pos="0 0 -0.02" size="0.35 0.35 0.02" material="grid"/>
    <site name="target" pos="0.05 0.18 0" size="0.02" material="target"/>
    <body name="upper_arm" pos="0 0 0">
      <joint name="shoulder"/>
      <geom name="upper_arm" fromto="0 0 0 0.12 0 0"/>
      <body name="forearm" pos="0.12 0 0">
        <joint name="elbow" range="-2.6 2.6" limited="true"/>
        <geom name="forearm" fromto="0 0 0 0.12 0 0"/>
        <site name="fingertip" pos="0.12 0 0" size="0.015" rgba=".2 .8 .2 1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="shoulder_motor" joint="shoulder"/>
    <motor name="elbow_motor" joint="elbow"/>
  </actuator>
  <sensor>
    <framepos name="tip_position" objtype="site" objname="fingertip"/>
    <jointvel name="elbow_speed" joint="elbow"/>
  </sensor>
</mujoco>
