# Parameters of the lateral_controller node (ROS 2 form). Units SI, angles in radians.
# ros2 run spherical_vpc_ros <executable> --ros-args --params-file lateral_controller.yaml
# Generated from the node's schema: python -m spherical_vpc_ros.nodes.schemas
lateral_controller:
  ros__parameters:
    # lifecycle state reached at start: 'active', 'inactive' (configured) or 'unconfigured' (read-only)
    autostart: "active"
    # the operator enable (~/enable) at start
    enabled_at_start: true
    # setpoint rate below half of this is degraded [Hz] (range 0 … 10000)
    expected_setpoint_hz: 25.0
    # gravity [m/s^2] (range 1 … 20)
    gravity_mps2: 9.81
    # faults this recent make the node degraded [s] (range 0.1 … 600)
    health_window_s: 5.0
    # older state/thrust triggers the level hold [s] (range 0.01 … 10)
    input_timeout_s: 0.2
    # mass (hover thrust = m g) [kg] (range 0.01 … 100)
    mass_kg: 0.71
    # thrust input/output limit as a multiple of m g (range 1 … 5)
    max_thrust_ratio: 2.0
    # yaw-rate command limit [rad/s] (range 0.01 … 20)
    max_yaw_rate_radps: 2.0
    # stale state/thrust: 'hold' (level hover command) or 'stop' (no command)
    on_stale_input: "hold"
    # frame of autopilot/attitude_target
    world_frame_id: "odom"
    lqri:
      # LQR weight on (v − v_ref)^2 [(s/m)^2] (range 1e-09 … 1e+06)
      q_velocity: 4.0
      # LQR weight on the integral state [1/m^2] (range 1e-12 … 1e+06)
      q_integral: 2.0
      # LQR weight on the tilt command [1/rad^2] (range 1e-09 … 1e+06)
      r_command: 20.0
      # pitch/roll command limit (anti-windup engages there) [rad] (range 0.01 … 1)
      max_tilt_rad: 0.436332313
      # controller sample time (the VPC's Ts) [s] (range 0.001 … 1)
      sample_time_s: 0.04
      # reference model a new speed reference is flown along (with feed-forward); 0: a step [s] (range 0 … 10)
      reference_time_constant_s: 0.03
      # share of max_tilt_rad the reference model's acceleration may take (range 0.01 … 1)
      feedforward_tilt_fraction: 0.8
