# Fig. 8: dynamic object, climbing at 0.1 m/s, gamma*=90, sigma*=70, epsilon=1.9
name: fig8_climbing_v010
description: "Fig. 8: dynamic object, climbing at 0.1 m/s, gamma*=90, sigma*=70, epsilon=1.9"
duration_s: 40.0
seed: 1
aircraft:
  position_ned: [-2.0, -0.2, -1.0]   # 2 m behind the object, 0.2 m to its left, 1 m up
  yaw_deg: 0.0                       # heading north, towards the object
  forward_speed_mps: 0.2
object:
  position_ned: [0.0, 0.0, -0.5]     # 0.5 m below the aircraft, 2 m ahead: TTC ≈ 10 s
  velocity_ned: [-0.0866, 0.0, -0.05]   # climbing, 0.1 m/s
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
    gamma_ref_deg: 90      # γ*: sign follows the side where the object first appears
    sigma_ref_deg: 70      # σ*: mirrored about 90° if the object first appears above
    stop_threshold: 1.9     # ε on J_OPT
