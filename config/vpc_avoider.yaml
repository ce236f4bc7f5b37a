# Parameters of the vpc_avoider node (ROS 2 form). Units SI, angles in radians.
# ros2 run spherical_vpc_ros <executable> --ros-args --params-file vpc_avoider.yaml
# Generated from the node's schema: python -m spherical_vpc_ros.nodes.schemas
vpc_avoider:
  ros__parameters:
    # lifecycle state reached at start: 'active', 'inactive' (configured) or 'unconfigured' (read-only)
    autostart: "active"
    # 'timer' (every Ts) or 'feature' (also on each feature, for the lowest latency)
    control_trigger: "timer"
    # the operator enable (~/enable) at start
    enabled_at_start: true
    # state rate below half of this is degraded [Hz] (range 0 … 10000)
    expected_state_hz: 20.0
    # frame of the published setpoints
    frame_id: "base_stabilized"
    # faults (rejections, solver failures, stale steps) this recent make the node degraded [s] (range 0.1 … 600)
    health_window_s: 5.0
    # drawn length of the bearing arrows (the range is unknown) [m] (range 0.01 … 100)
    marker_bearing_length_m: 2.0
    # markers not refreshed for this long vanish [s] (range 0.01 … 60)
    marker_lifetime_s: 0.5
    # stale or no state: 'hold' (hover-hold command) or 'stop' (no command: the autopilot's failsafe acts)
    on_stale_state: "hold"
    # publish vpc/markers for RViz
    publish_markers: true
    # state older than this triggers the safe hold [s] (range 0.01 … 10)
    state_timeout_s: 0.2
    # frame of autopilot/velocity_setpoint: 'body' (FLU) or 'local_enu' (MAVROS cmd_vel)
    velocity_setpoint_frame: "body"
    # frame of the predicted path
    world_frame_id: "odom"
    avoidance:
      # 'first_detection' (mirror s* to the object's side) or 'fixed'
      reference_mode: "first_detection"
      # σ* (≠ π/2) [rad] (range 0.001 … 3.14159)
      sigma_ref: 1.396263402
      # γ* (|γ*| ≥ π/2 for a divergent spiral) [rad] (range -3.14159 … 3.14159)
      gamma_ref: 1.919862177
      # 'los_rate' (rule of the road) or 'position' (paper)
      side_selection: "los_rate"
      # detections collected before engaging [s] (range 0 … 10)
      engage_window_s: 0.4
      # slower LOS rotation uses the position rule [rad/s] (range 0 … 10)
      los_rate_threshold: 0.01
      # on a collision course, an object ahead beyond this bearing is passed behind [rad] (range 0 … 1.5708)
      pass_behind_bearing: 0.698131701
      # on a collision course, an object aft of this bearing is put on the other side [rad] (range 1.5708 … 3.14159)
      mirror_aft_bearing: 2.094395102
      # within this of the nose / horizon the side is the preference (turn right, pass above) [rad] (range 0 … 0.785398)
      side_deadband: 0.052359878
      # γ* is at least this further aft than the object's first γ (never turn towards it) [rad] (range 0 … 3.14159)
      turn_away_margin: 0.698131701
      # largest magnitude of γ* chosen that way [rad] (range 0 … 3.14159)
      max_gamma_ref: 2.617993878
      # σ* brings the object at most this far towards the horizon from its first σ [rad] (range 0 … 1.5708)
      sigma_toward_allowance: 0.261799388
      # largest offset of σ* from the horizon (π/2) chosen that way [rad] (range 0 … 1.5708)
      max_sigma_ref_offset: 1.047197551
      # smallest offset of σ* from the horizon for an object first seen aft of the beam [rad] (range 0 … 1.5708)
      aft_sigma_ref_offset: 0.523598776
      # an object first seen at the edge of a view limited in azimuth: σ* takes it at least this much further from the horizon than its first σ (a vertical escape) [rad] (range 0 … 1.5708)
      limited_view_sigma_margin: 0.523598776
      # first seen less than this inside a limited view's edge (or beyond it): just come in from the side (limited_view_sigma_margin and the edge escape apply) [rad] (range 0 … 1.5708)
      edge_entry_depth: 0.087266463
      # edge escape: from such an object's first detection, climb (object at or below the horizon) or descend this far from the held altitude at full rate, and stay at least that far while avoiding and flying on past it; range is unknown, so this is the separation wanted (≥ the safety radius); 0 = off [m] (range 0 … 50)
      edge_escape_altitude_m: 0.6
      # the vertical-speed loop of the edge escape and of the altitude guard: stiff, so that the thrust bound sets how fast it reaches the v_z bound or brakes a descent [1/s] (range 0.1 … 100)
      escape_vertical_speed_gain: 8.0
      # forward speed during the edge escape (until the object is lost at the view's edge or the stop), the top-edge look and HOLD after a loss over the view's top or bottom edge forward of the beam, as a multiple of model.forward_speed_mps: −1 backs off at cruise speed, 0 stops, 1 flies on (range -1 … 1)
      edge_escape_speed_ratio: -1.0
      # side-step of an edge entry at a side (azimuth) edge: lateral speed away from the object, this × model.forward_speed_mps × |sin γ₀|, for edge_sidestep_s from its first detection; 0 = off (range 0 … 2)
      edge_sidestep_speed_ratio: 1.5
      # how long an edge entry's side-step lasts from its first detection; 0 = off [s] (range 0 … 60)
      edge_sidestep_s: 1.0
      # an object lost over the top or bottom edge of a limited view: HOLD flies this much further from it vertically than the altitude it would fly on at; 0 = off [m] (range 0 … 10)
      lost_edge_escape_altitude_m: 0.6
      # an object lost at a side (azimuth) edge of a limited view: HOLD flies on past it at this × model.forward_speed_mps (and the bottom-edge look speeds up to it) (range 1 … 3)
      lost_edge_speed_ratio: 2.0
      # side escape: an object first seen at least this far off the nose where the view sees every azimuth is escaped vertically from its engagement on (as the edge escape) and, unless its line of sight already turns aft, backed off from while forward of the beam; π = off [rad] (range 0 … 3.14159)
      side_escape_bearing: 0.34906585
      # longest back-off of a side escape (the constant-bearing watch starts again then) [s] (range 0 … 60)
      side_escape_backoff_s: 2.0
      # while avoiding, a line of sight turning slower is a collision course [rad/s] (range 0 … 10)
      constant_bearing_rate: 0.03
      # window over which the line-of-sight rate is measured [s] (range 0.001 … 60)
      constant_bearing_window_s: 2.0
      # the window starts this long after engaging [s] (range 0 … 60)
      constant_bearing_settle_s: 2.0
      # move γ* to the other side once on a constant bearing
      switch_side_on_constant_bearing: true
      # a view limited in azimuth switches sides on a constant bearing (across the nose) only for an object first seen at least this far off the nose; nearer, it gives the view up [rad] (range 0 … 1.5708)
      limited_view_switch_bearing: 0.436332313
      # ε: stop when J_OPT ≤ ε after engaging (range 1e-09 … 1e+06)
      stop_threshold: 0.6
      # no stop before this long in AVOID [s] (range 0 … 10000)
      min_avoid_time_s: 2.0
      # predict a lost feature this long [s] (range 0 … 60)
      lost_feature_timeout_s: 0.5
      # 'hold' (stop and wait) or 'resume'
      on_feature_lost: "hold"
      # HOLD ends (stop, resume) after this [s] (range 0 … 10000)
      max_hold_s: 5.0
      # feature losses allowed in one engagement; the next one resumes (range 0 … 1000)
      max_feature_losses: 3
      # detections ignored this long after a stop (RESUME); not after stopped_passed_out_of_view, whose object seen again engages at once [s] (range 0 … 10000)
      rearm_delay_s: 5.0
      # return look: after an object lost at the edge of a view limited in azimuth and not seen again, CRUISE first turns to the old heading plus this towards the side of the old course the object was last on and holds it return_look_s, then flies the old heading; 0 = off [rad] (range 0 … 3.14159)
      return_look_angle: 1.047197551
      # how long the return look holds its heading once there, and how long the top-edge look (detections stopped at a limited view's top edge before the engagement window completed) backs off at edge_escape_speed_ratio, or the bottom-edge look speeds up to lost_edge_speed_ratio; 0 = off [s] (range 0 … 60)
      return_look_s: 2.0
      # forward speed while a look turns and holds its heading (the return look, and the look when detections stop at a side edge before the engagement window completes), × the held forward speed; 0 = turns on the spot, 1 = at cruise speed (range 0 … 1)
      return_look_speed_ratio: 1.0
      # after a J_OPT ≤ ε stop in a view limited in azimuth, or a loss at its edge for good when the object was last seen below the horizon and the return would descend, CRUISE keeps the altitude RESUME flew on at this long after re-arming before returning to the old one; 0 = at once [s] (range 0 … 120)
      altitude_return_delay_s: 5.0
      # after an engagement, an object aft and drifting aft does not engage again
      ignore_passed_objects: true
      # AVOID/HOLD ends (stop, resume) after this [s] (range 0.001 … 10000)
      max_avoid_time_s: 30.0
      # altitude floor (−z) the avoider never goes below [m] (range -10000 … 10000)
      min_altitude_m: 0.3
      # altitude ceiling (−z) the avoider never exceeds [m] (range -10000 … 10000)
      max_altitude_m: 50.0
      # while avoiding, the altitude stays this close to the one held before [m] (range 0.001 … 10000)
      max_altitude_excursion_m: 3.0
      # the altitude guard also acts on the altitude predicted this far ahead [s] (range 0 … 60)
      altitude_guard_lead_s: 1.0
      # features stamped further ahead of the state are rejected [s] (range 0 … 60)
      max_feature_lead_s: 0.5
      # predict each feature from its image stamp to the control time (model + commands)
      delay_compensation: true
      # command history kept for the prediction; older features are used as they are [s] (range 0 … 10)
      max_compensated_delay_s: 0.5
      # with delay_compensation: the VPC's initial ω_z is eq. (10) on the commands issued plus the estimate's offset from it low-passed with this time constant (the estimate's noise kept out of every solve); 0: the estimate as it is [s] (range 0 … 60)
      yaw_rate_observer_s: 0.5
      # while engaged or resuming, estimate the object's motion from bearings and the aircraft's own motion and evade a predicted pass inside evasion_guard_radius_m
      evasion: true
      # a predicted pass (flying on as now) nearer than this starts an evasion [m] (range 0.001 … 100)
      evasion_guard_radius_m: 0.8
      # how far ahead the evasion's passes are predicted [s] (range 0.001 … 60)
      evasion_horizon_s: 6.0
      # lines of sight of the last this long make the object-motion fit [s] (range 0.1 … 60)
      evasion_window_s: 3.0
      # an object-motion fit is used only with its range's relative standard error below this (range 0.001 … 10)
      evasion_max_range_error_ratio: 0.2
      # ... and its velocity's standard error below this [m/s] (range 0.001 … 10)
      evasion_max_velocity_error_mps: 0.1
      # horizontal speed of an evasion × the model's forward speed (0: it hovers or only climbs or descends) (range 0 … 3)
      evasion_speed_ratio: 1.0
      # the time constant of the aircraft's velocity response the evasion planner assumes [s] (range 0 … 10)
      evasion_response_s: 0.4
      # 1σ bearing error: the least error an object-motion fit is given [rad] (range 0 … 0.5)
      evasion_bearing_noise: 0.002617994
      # camera rig coverage (24a): boxes [σ_min, σ_max, γ_min, γ_max, …] in the level frame, 4 numbers a box; [0, π, −π, π] = the whole sphere (no view constraint) [rad]
      coverage: [0.0, 3.141592654, -3.141592654, 3.141592654]
      # cruise/resume heading loop gain [1/s] (range 0.001 … 100)
      heading_gain: 1.0
      # cruise/resume altitude loop gain [1/s] (range 0.001 … 100)
      altitude_gain: 1.0
      # cruise/resume vertical-speed loop gain [1/s] (range 0.001 … 100)
      vertical_speed_gain: 2.0
    bounds:
      # lower colatitude bound, eq. (24a) [rad] (range 0.001 … 3.14159)
      sigma_min: 0.34906585
      # upper colatitude bound, eq. (24a) [rad] (range 0.001 … 3.14159)
      sigma_max: 2.792526803
      # lower azimuth bound over the horizon (−inf: none) [rad]
      gamma_min: -.inf
      # upper azimuth bound over the horizon (inf: none) [rad]
      gamma_max: .inf
      # lower thrust bound / hover thrust m g, eq. (24b) (range 0 … 5)
      thrust_min_ratio: 0.8
      # upper thrust bound / hover thrust m g, eq. (24b) (range 0 … 5)
      thrust_max_ratio: 1.2
      # lower yaw-rate command bound (FRD), eq. (24b) [rad/s] (range -10 … 10)
      yaw_rate_cmd_min: -0.8
      # upper yaw-rate command bound (FRD), eq. (24b) [rad/s] (range -10 … 10)
      yaw_rate_cmd_max: 0.8
      # lower vertical-velocity bound (positive down), eq. (24c) [m/s] (range -20 … 20)
      v_z_min: -0.4
      # upper vertical-velocity bound (positive down), eq. (24c) [m/s] (range -20 … 20)
      v_z_max: 0.4
      # lower yaw-rate state bound, eq. (24c) [rad/s] (range -10 … 10)
      omega_z_min: -0.8
      # upper yaw-rate state bound, eq. (24c) [rad/s] (range -10 … 10)
      omega_z_max: 0.8
    cost:
      # diag Q over [ψ, v_z, ω_z, σ, γ] (stage cost (22)), all > 0
      q_diag: [0.5, 2.0, 0.1, 40.0, 40.0]
      # diag R over [u_T − m g, u_ω] (stage cost (22)), all ≥ 0
      r_diag: [2.0, 0.5]
      # diag P over [ψ, v_z, ω_z, σ, γ] (terminal cost (23))
      p_diag: [1.0, 4.0, 0.2, 80.0, 80.0]
    model:
      # aircraft mass m, eq. (9) [kg] (range 0.01 … 100)
      mass_kg: 0.71
      # gravitational acceleration g [m/s^2] (range 1 … 20)
      gravity_mps2: 9.81
      # yaw damping λ of eq. (10) [1/s] (range 0.1 … 50)
      yaw_damping: 5.9
      # r*, fixed range used by the Jacobian (16)-(17) [m] (range 0.1 … 1000)
      reference_range_m: 2.0
      # v_x during avoidance; the lateral LQRI's reference [m/s] (range 0 … 20)
      forward_speed_mps: 0.2
    solver:
      # prediction = control horizon N (read-only) [steps] (range 1 … 200)
      horizon: 10
      # sample time Ts (read-only) [s] (range 0.001 … 1)
      sample_time_s: 0.04
      # RK4 steps per sample (read-only) (range 1 … 20)
      rk4_substeps: 1
      # 'converged' (KKT ≤ tolerance) or 'rti' (one iteration)
      mode: "converged"
      # KKT tolerance of the converged mode (range 1e-12 … 1)
      kkt_tolerance: 1e-06
      # SQP iteration limit of the converged mode (range 1 … 100)
      max_iterations: 15
      # 'line_search' (backtracking on J + μ·violation) or 'none' (full Gauss–Newton steps)
      globalization: "line_search"
