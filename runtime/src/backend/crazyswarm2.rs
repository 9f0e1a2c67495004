//! Crazyswarm2 over ROS 2 (ros2-client).
