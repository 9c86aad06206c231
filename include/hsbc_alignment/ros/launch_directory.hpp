#pragma once
// Relative paths in launch arguments (task:=robot.yaml, session_dir:=s1, dataset:=s1/preferences.log) mean the
// directory roslaunch was started in. roslaunch starts its nodes in ROS_HOME (~/.ros), so a node that finds itself
// there moves to the directory of the roslaunch (or rostest) process that started it, found among its ancestors
// (scripts/respawn_node.py may stand between). A node started by rosrun, from a shell or by a launch file's
// cwd="node" stays where it is.
#include <string>

namespace hsbc_ros {

/// The working directory of the nearest ancestor process that is roslaunch or rostest; "" when there is none.
std::string launcher_directory();

/// Where a node in `here` moves: `launcher` when `here` is ROS_HOME (`ros_home`: the ROS_HOME variable, relative
/// ones taken from the launcher's directory as roslaunch does; empty: `home`/.ros) and `launcher` is another
/// directory; else "".
std::string launch_directory_for(const std::string& here, const std::string& ros_home, const std::string& home,
                                 const std::string& launcher);

/// Moves this process as above; returns the directory it moved to, or "".
std::string use_launch_directory();

}  // namespace hsbc_ros
