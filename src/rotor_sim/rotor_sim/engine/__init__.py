"""The simulator without ROS: one control period at a time, real-time ticks, delay line, statistics, trajectories."""
