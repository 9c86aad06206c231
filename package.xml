<?xml version="1.0"?>
<package format="2">
  <name>hsbc_alignment</name>
  <version>0.1.0</version>
  <description>
    Robust reward alignment from noisy human preferences: HSBC (Hypothesis Space Batch Cutting, ICML 2025)
    with a MuJoCo simulator and an MPPI planner. A ROS-free core library and thin ROS nodes over it.
  </description>
  <maintainer email="dev@hsbc-alignment.invalid">hsbc_alignment developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <build_depend>eigen</build_depend>
  <build_depend>yaml-cpp</build_depend>
  <depend>muparser</depend>
  <build_depend>message_generation</build_depend>
  <depend>libmujoco-dev</depend>
  <depend>roscpp</depend>
  <depend>std_msgs</depend>
  <depend>std_srvs</depend>
  <depend>sensor_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>visualization_msgs</depend>
  <depend>actionlib_msgs</depend>
  <depend>actionlib</depend>
  <depend>tf2_ros</depend>
  <depend>rosbag_storage</depend>
  <exec_depend>rosbag</exec_depend>
  <depend>rviz</depend>
  <depend>pluginlib</depend>
  <exec_depend>message_runtime</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <test_depend>rosunit</test_depend>
  <test_depend>rostest</test_depend>
  <test_depend>python3-nose</test_depend>
  <test_depend>roslaunch</test_depend>
  <export>
    <rviz plugin="${prefix}/plugin_description.xml"/>
  </export>
</package>
