//! Unity ROS-TCP-Endpoint server.
