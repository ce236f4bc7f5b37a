# Parameters of the vpc_avoider node (ROS 2 form). Units SI, angles in radians.
# Start with: ros2 run spherical_vpc_ros vpc_avoider --ros-args --params-file <this file>
vpc_avoider:
  ros__parameters:
    # state older than this triggers the safe hold [s]
    state_timeout_s: 0.2
    # frame of the published setpoints
    frame_id: "base_stabilized"
    # frame of the predicted path
    world_frame_id: "odom"
    model:
      # aircraft mass m, eq. (9) [kg]
      mass_kg: 0.71
      # gravitational acceleration g [m/s^2]
      gravity_mps2: 9.81
      # yaw damping λ of eq. (10) [1/s]
      yaw_damping: 5.9
      # r*, fixed range used by the Jacobian (16)-(17) [m]
      reference_range_m: 2.0
      # v_x during avoidance; the lateral LQRI's reference [m/s]
      forward_speed_mps: 0.2
    cost:
      # diag Q over [ψ, v_z, ω_z, σ, γ] (stage cost (22)), all > 0
      q_diag: [0.5, 2.0, 0.1, 40.0, 40.0]
      # diag R over [u_T − m g, u_ω] (stage cost (22)), all ≥ 0
      r_diag: [2.0, 0.5]
      # diag P over [ψ, v_z, ω_z, σ, γ] (terminal cost (23))
      p_diag: [1.0, 4.0, 0.2, 80.0, 80.0]
    bounds:
      # lower colatitude bound, eq. (24a) [rad]
      sigma_min: 0.349066
      # upper colatitude bound, eq. (24a) [rad]
      sigma_max: 2.792527
      # lower azimuth bound over the horizon (−inf: none) [rad]
      gamma_min: -.inf
      # upper azimuth bound over the horizon (inf: none) [rad]
      gamma_max: .inf
      # lower thrust command bound, eq. (24b) [N]
      thrust_min_n: 5.57208
      # upper thrust command bound, eq. (24b) [N]
      thrust_max_n: 8.35812
      # lower yaw-rate command bound (FRD), eq. (24b) [rad/s]
      yaw_rate_cmd_min: -0.8
      # upper yaw-rate command bound (FRD), eq. (24b) [rad/s]
      yaw_rate_cmd_max: 0.8
      # lower vertical-velocity bound (positive down), eq. (24c) [m/s]
      v_z_min: -0.4
      # upper vertical-velocity bound (positive down), eq. (24c) [m/s]
      v_z_max: 0.4
      # lower yaw-rate state bound, eq. (24c) [rad/s]
      omega_z_min: -0.8
      # upper yaw-rate state bound, eq. (24c) [rad/s]
      omega_z_max: 0.8
    solver:
      # prediction = control horizon N (read-only) [steps]
      horizon: 10
      # sample time Ts (read-only) [s]
      sample_time_s: 0.04
      # RK4 steps per sample (read-only)
      rk4_substeps: 1
      # 'converged' (KKT ≤ tolerance) or 'rti' (one iteration)
      mode: "converged"
      # KKT tolerance of the converged mode
      kkt_tolerance: 1e-06
      # SQP iteration limit of the converged mode
      max_iterations: 15
    avoidance:
      # 'first_detection' (mirror s* to the object's side) or 'fixed'
      reference_mode: "first_detection"
      # σ* (≠ π/2) [rad]
      sigma_ref: 1.396263
      # γ* (|γ*| ≥ π/2 for a divergent spiral) [rad]
      gamma_ref: 1.919862
      # 'los_rate' (rule of the road) or 'position' (paper)
      side_selection: "los_rate"
      # detections collected before engaging [s]
      engage_window_s: 0.4
      # slower LOS rotation uses the position rule [rad/s]
      los_rate_threshold: 0.01
      # ε: stop when J_OPT ≤ ε after engaging
      stop_threshold: 0.6
      # no stop before this long in AVOID [s]
      min_avoid_time_s: 2.0
      # predict a lost feature this long [s]
      lost_feature_timeout_s: 0.5
      # 'hold' (stop and wait) or 'resume'
      on_feature_lost: "hold"
      # detections ignored this long after RESUME [s]
      rearm_delay_s: 5.0
      # cruise/resume heading loop gain [1/s]
      heading_gain: 1.0
      # cruise/resume altitude loop gain [1/s]
      altitude_gain: 1.0
      # cruise/resume vertical-speed loop gain [1/s]
      vertical_speed_gain: 2.0
