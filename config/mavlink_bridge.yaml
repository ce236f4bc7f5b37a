# Parameters of the mavlink_bridge node (ROS 2 form). Units SI, angles in radians.
# ros2 run spherical_vpc_ros <executable> --ros-args --params-file mavlink_bridge.yaml
# Generated from the node's schema: python -m spherical_vpc_ros.nodes.schemas
mavlink_bridge:
  ros__parameters:
    # gravity g [m/s^2] (range 1 … 20)
    gravity_mps2: 9.81
    # HEARTBEAT rate [Hz] (range 0.2 … 50) (read-only)
    heartbeat_hz: 1.0
    # normalised thrust that holds m g (range 0.05 … 0.95)
    hover_throttle: 0.5
    # older inputs stop the setpoints [s] (range 0.01 … 10)
    input_timeout_s: 0.5
    # mass m (hover thrust m g) [kg] (range 0.01 … 100)
    mass_kg: 0.71
    # 'velocity' (SET_POSITION_TARGET_LOCAL_NED) or 'attitude'
    output: "velocity"
    # our component id (onboard computer) (range 1 … 255) (read-only)
    source_component: 191
    # our MAVLink system id (range 1 … 255) (read-only)
    source_system: 1
    # the autopilot's component id (range 0 … 255) (read-only)
    target_component: 1
    # the autopilot's system id (range 1 … 255) (read-only)
    target_system: 1
    # pymavlink connection URL (read-only)
    url: "udpout:127.0.0.1:14540"
    # 'local_ned' or 'body_ned'
    velocity_frame: "local_ned"
