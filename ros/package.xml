<?xml version="1.0"?>
<!-- Makes this folder a ROS package, so that roslaunch finds the two nodes in scripts/:
     export ROS_PACKAGE_PATH=$PWD/ros:$ROS_PACKAGE_PATH (forestnav itself is a pip package). -->
<package format="2">
  <name>forestnav</name>
  <version>0.1.0</version>
  <description>forestnav's navigator and simulated machine as ROS 1 nodes</description>
  <maintainer email="forestnav@example.org">forestnav</maintainer>
  <license>MIT</license>
  <buildtool_depend>catkin</buildtool_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>tf2_ros</exec_depend>
  <exec_depend>rosbag</exec_depend>
</package>
