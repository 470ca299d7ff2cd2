# One service per node, one parameter file, a volume for bags and recordings.
#   docker compose -f docker/compose.yaml up --build
# The nodes discover each other over the compose network (ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET).
x-node: &node
  build:
    context: ..
    dockerfile: docker/Dockerfile
  image: rotor-twin
  environment:
    ROS_DOMAIN_ID: "42"
    ROS_AUTOMATIC_DISCOVERY_RANGE: SUBNET
    RERUN_ANALYTICS: "0"
  volumes:
    - bags:/ws/runs

services:
  controller:
    <<: *node
    command: ["ros2", "run", "rotor_controller", "controller_node", "--ros-args",
              "--params-file", "/ws/config/default.yaml", "-p", "input_policy:=strict"]
  monitor:
    <<: *node
    command: ["ros2", "run", "rotor_monitor", "monitor_node", "--ros-args",
              "--params-file", "/ws/config/default.yaml", "-p", "summary_file:=/ws/runs/monitor_summary.json"]
  sim:
    <<: *node
    depends_on: [controller, monitor]
    command: ["ros2", "run", "rotor_sim", "sim_node", "--ros-args",
              "--params-file", "/ws/config/default.yaml", "-p", "wait_subscribers:=2", "-p", "input_policy:=strict"]

volumes:
  bags:
