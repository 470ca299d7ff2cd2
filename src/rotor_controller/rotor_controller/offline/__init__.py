"""The closed loop without ROS: the sampled-data reference, the continuous law, batches."""
