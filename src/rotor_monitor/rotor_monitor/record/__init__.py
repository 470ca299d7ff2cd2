"""Recording: the rosbag2 MCAP writer, reader and recovery, message definitions, the topic recorder."""
