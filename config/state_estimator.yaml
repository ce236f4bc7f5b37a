# Parameters of the state_estimator node (ROS 2 form). Units SI, angles in radians.
# ros2 run spherical_vpc_ros <executable> --ros-args --params-file state_estimator.yaml
# Generated from the node's schema: python -m spherical_vpc_ros.nodes.schemas
state_estimator:
  ros__parameters:
    # frame of the published twist
    child_frame_id: "base_stabilized"
    # pose rate below half of this is degraded [Hz] (range 0 … 10000)
    expected_pose_hz: 20.0
    # world frame of the published pose
    frame_id: "odom"
    # rejections this recent make the node degraded [s] (range 0.1 … 600)
    health_window_s: 5.0
    # 'mocap' (PoseStamped) or 'odometry' (nav_msgs/Odometry); fixed at start (read-only)
    source: "mocap"
    # fuse û's yaw rate and thrust into the model
    use_command_inputs: true
    ekf:
      # mocap position noise σ [m] (range 1e-06 … 10)
      position_noise_m: 0.002
      # mocap yaw noise σ [rad] (range 1e-06 … 1)
      yaw_noise_rad: 0.005
      # horizontal acceleration spectral density [(m/s^2)^2 s] (range 1e-09 … 1000)
      accel_noise: 0.1
      # yaw acceleration spectral density [(rad/s^2)^2 s] (range 1e-09 … 1000)
      yaw_accel_noise: 0.3
      # vertical acceleration spectral density [(m/s^2)^2 s] (range 1e-09 … 1000)
      vertical_accel_noise: 0.1
      # λ of eq. (10) when the yaw-rate command is fused [1/s] (range 0.01 … 100)
      yaw_damping: 5.9
      # mass for the thrust input (eq. 9) [kg] (range 0.01 … 100)
      mass_kg: 0.71
      # gravity [m/s^2] (range 1 … 20)
      gravity_mps2: 9.81
      # longer gaps re-initialise the filter [s] (range 0.001 … 60)
      max_gap_s: 0.5
      # χ² (4 dof) gate on the mocap innovation; above: outlier (range 1 … 1e+06)
      innovation_gate: 40.0
      # rejections in a row that re-initialise the filter (range 1 … 10000)
      rejections_before_reset: 25
      # stamps further ahead of the node clock are rejected [s] (range 0 … 3600)
      max_future_s: 0.5
      # positions farther from the origin are rejected [m] (range 1 … 1e+07)
      max_abs_position_m: 100000.0
      # thrust inputs above this × m g are not fused (range 1 … 10)
      max_thrust_ratio: 3.0
      # larger yaw-rate inputs are not fused [rad/s] (range 0.1 … 100)
      max_yaw_rate_input: 10.0
