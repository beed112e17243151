"""ROS 2 nodes over the physics core: thin shells (rclpy imported only here)."""
