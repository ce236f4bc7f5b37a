# Fig. 5: avoidance, gamma*=110, sigma*=80, epsilon=0.6
name: fig5
description: "Fig. 5: avoidance, gamma*=110, sigma*=80, epsilon=0.6"
duration_s: 40.0
seed: 1
aircraft:
  position_ned: [-2.0, -0.2, -1.0]   # 2 m behind the object, 0.2 m to its left, 1 m up
  yaw_deg: 0.0                       # heading north, towards the object
  forward_speed_mps: 0.2
object:
  position_ned: [0.0, 0.0, -0.5]     # 0.5 m below the aircraft, 2 m ahead: TTC ≈ 10 s
  velocity_ned: [0.0, 0.0, 0.0]
  safety_radius_m: 0.5
sensor:
  mode: virtual                      # the paper's virtual point on the full sphere
  rate_hz: 25.0
  feature_noise_deg: 0.1
  camera:                            # rendered for the image pipeline: the paper's camera
    mount_azimuth_deg: 135.0         # (back-right, fig. 1a), where the spiral keeps the object
mocap:
  rate_hz: 100.0
  position_noise_m: 0.001
  yaw_noise_rad: 0.003
vpc:
  avoidance:
    gamma_ref_deg: 110      # γ*: sign follows the side where the object first appears
    sigma_ref_deg: 80      # σ*: mirrored about 90° if the object first appears above
    stop_threshold: 0.6     # ε on J_OPT
