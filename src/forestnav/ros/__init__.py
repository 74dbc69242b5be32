"""The ROS 1 adapters: `convert` is pure; `messages`, `node` and `sim_node` need rospy (a ROS install)."""
