# Parameters of the sim node (ROS 2 form). Units SI, angles in radians.
# ros2 run spherical_vpc_ros <executable> --ros-args --params-file sim.yaml
# Generated from the node's schema: python -m spherical_vpc_ros.nodes.schemas
sim:
  ros__parameters:
    # older commands are replaced by hover [s] (range 0.01 … 10)
    command_timeout_s: 0.3
    # world frame (ENU)
    frame_id: "odom"
    # start flying once this many nodes subscribe to mocap/pose (the estimator, plus the recorder when recording) (range 0 … 100)
    min_mocap_subscribers: 1
    # render and publish camera images
    publish_images: true
    # simulated seconds per wall second (range 0.05 … 20)
    real_time_factor: 1.0
    # scenario name (in config/scenarios) or path to a YAML
    scenario: "fig5"
    # once the graph is up, wait this long (sim time, world frozen) so every process has finished starting [s] (range 0 … 60)
    startup_delay_s: 2.0
