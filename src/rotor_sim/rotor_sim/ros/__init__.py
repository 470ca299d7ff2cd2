"""What the three nodes share on the ROS side: the topic table, parameters, messages, node main, input health."""
