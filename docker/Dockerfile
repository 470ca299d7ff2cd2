# The twin on a full ROS 2 Jazzy install: the three packages built with colcon.
#   docker build -f docker/Dockerfile -t rotor-twin .          (from the repository root)
#   docker run --rm rotor-twin                                  (launches the twin, default preset)
FROM ros:jazzy-ros-base

RUN apt-get update && apt-get install -y --no-install-recommends \
        python3-pip python3-numpy python3-scipy python3-yaml python3-matplotlib python3-psutil python3-tqdm \
        ros-jazzy-launch-ros ros-jazzy-rosbag2-storage-mcap \
    && rm -rf /var/lib/apt/lists/*
# Not packaged by Ubuntu/ROS: the JIT and the recording/visualisation libraries (versions as requirements.txt)
RUN pip3 install --no-cache-dir --break-system-packages \
        numba==0.68.1 mcap==1.6.0 mcap-ros2-support==0.6.0 rerun-sdk==0.41.0

WORKDIR /ws
COPY src/rotor_sim src/rotor_sim
COPY src/rotor_controller src/rotor_controller
COPY src/rotor_monitor src/rotor_monitor
COPY ros_ws/config config
COPY ros_ws/launch launch
RUN . /opt/ros/jazzy/setup.sh && colcon build --base-paths src --event-handlers console_direct-

COPY docker/entrypoint.sh /entrypoint.sh
ENV ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET RERUN_ANALYTICS=0
ENTRYPOINT ["/entrypoint.sh"]
CMD ["ros2", "launch", "/ws/launch/twin.launch.py", "params_file:=/ws/config/default.yaml"]
