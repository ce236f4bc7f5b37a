# Fig. 4: spiral tracking gamma*=120, sigma*=80 with the virtual point
name: fig4_virtual
description: "Fig. 4: spiral tracking gamma*=120, sigma*=80 with the virtual point"
duration_s: 30.0
seed: 1
aircraft:
  position_ned: [-2.0, -0.2, -1.0]   # 2 m behind the object, 0.2 m to its left, 1 m up
  yaw_deg: -100.0                    # object starts back-right, inside the camera's view
  forward_speed_mps: 0.2
object:
  position_ned: [0.0, 0.0, -0.5]     # 0.5 m below the aircraft, 2 m ahead: TTC ≈ 10 s
  velocity_ned: [0.0, 0.0, 0.0]
  safety_radius_m: 0.5
sensor:
  mode: virtual                      # the paper's virtual point on the full sphere
  rate_hz: 25.0
  feature_noise_deg: 0.1
mocap:
  rate_hz: 100.0
  position_noise_m: 0.001
  yaw_noise_rad: 0.003
vpc:
  avoidance:
    reference_mode: fixed   # fig. 4 tracks the paper's s* as given (no choice of s* per encounter)
    gamma_ref_deg: 120      # γ* = +120°: the object starts on the right
    sigma_ref_deg: 80       # σ* = 80°: the object is below
    stop_threshold: 0.6     # ε on J_OPT
    min_avoid_time_s: 30.0  # spiral tracking (fig. 4): no stop within the run
