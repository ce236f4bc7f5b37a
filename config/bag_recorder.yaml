# Parameters of the bag_recorder node (ROS 2 form). Units SI, angles in radians.
# ros2 run spherical_vpc_ros <executable> --ros-args --params-file bag_recorder.yaml
# Generated from the node's schema: python -m spherical_vpc_ros.nodes.schemas
bag_recorder:
  ros__parameters:
    # MCAP chunk compression: 'zstd', 'lz4' or 'none'
    compression: "zstd"
    # how often new topics are looked for [s] (range 0.01 … 10)
    discovery_period_s: 0.2
    # split into a new file after this long (0: never) [s] (range 0 … 1e+09)
    max_bag_duration_s: 0.0
    # split into a new file at this size (0: never) [B] (range 0 … 4.61169e+18)
    max_bag_size: 0
    # metadata.yaml rewritten this often while recording [s] (range 0.05 … 3600)
    metadata_period_s: 1.0
    # bag directory to create (refused if it exists)
    output: "runs/bag"
    # topics to record; [''] = every discovered topic
    topics: [""]
    # 'topic:pkg/msg/Type' entries subscribed at start-up, before any publisher exists (nothing early is missed)
    typed_topics: [""]
