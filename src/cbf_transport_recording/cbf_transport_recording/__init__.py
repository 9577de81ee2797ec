"""Recording: the rosbag2 (MCAP) of every topic, written crash-safe by the recorder node, and read back as numpy arrays without the workspace."""
