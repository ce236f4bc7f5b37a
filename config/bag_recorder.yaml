# Parameters of the bag_recorder node (ROS 2 form). Units SI, angles in radians.
# ros2 run spherical_vpc_ros <executable> --ros-args --params-file bag_recorder.yaml
# Generated from the node's schema: python -m spherical_vpc_ros.nodes.schemas
bag_recorder:
  ros__parameters:
    # how often new topics are looked for [s] (range 0.01 … 10)
    discovery_period_s: 0.2
    # bag directory to create (must not exist)
    output: "runs/bag"
    # topics to record; [''] = every discovered topic
    topics: [""]
    # 'topic:pkg/msg/Type' entries subscribed at start-up, before any publisher exists (nothing early is missed)
    typed_topics: [""]
