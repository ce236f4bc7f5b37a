# Encounter model for Monte Carlo campaigns (spherical_vpc_ros.sim.encounters).
# Every encounter is on a collision course by construction: the object is placed so that,
# if nobody avoided, it would pass within `miss_fraction` × the safety radius of the
# aircraft `time_to_collision_s` after the start. Ranges [lo, hi] are drawn uniformly.
# Angles in degrees; speeds of the object as multiples of the aircraft's.
aircraft_speed_mps: 0.2
altitude_m: 1.0
safety_radius_m: 0.5
duration_s: 40.0
time_to_collision_s: [10.0, 20.0]
miss_fraction: [0.0, 0.8]       # closest approach without avoidance / safety radius
heading_deg: [-180.0, 180.0]    # the aircraft's initial heading
sensor:
  # Drawn from this list: 'virtual' (the paper's virtual point, whole sphere), 'camera' (one
  # forward perspective camera) or a rig named below.
  mode: [virtual]
  rigs:                         # the keys of a scenario's sensor.cameras
    forward_camera:             # one 90° perspective camera looking ahead
      - {name: front, width: 640, height: 480, horizontal_fov_deg: 90.0, pixel_noise_px: 0.7}
    fisheye_rig:                # two 200° equidistant fisheyes (1280×1024), ahead and astern
      - {name: front, lens: equidistant, width: 1280, height: 1024, horizontal_fov_deg: 200.0,
         mount_azimuth_deg: 0.0, pixel_noise_px: 0.7}
      - {name: rear, lens: equidistant, width: 1280, height: 1024, horizontal_fov_deg: 200.0,
         mount_azimuth_deg: 180.0, pixel_noise_px: 0.7}
  feature_noise_deg: 0.1
  delay_s: [0.0, 0.1]
  miss_probability: [0.0, 0.2]
  # A camera's detector reports the object from the frame that confirms its track (its HMM
  # score at the target reaching the threshold): the target's single-frame SNR (6, the
  # evidence cap: two frames in a row confirm it; null: every detection reported).
  target_snr: 6.0
classes:
  # bearing_deg: direction of the object's velocity relative to the aircraft's heading
  # (0 = same way, 90 = towards the aircraft's right); mirror: also draw the negative.
  # climb_deg: flight-path angle of the object (positive climbs).
  static:        {speed_ratio: [0.0, 0.0]}
  head_on:       {speed_ratio: [0.2, 3.0], bearing_deg: [165.0, 195.0], climb_deg: [-5.0, 5.0]}
  crossing_left: {speed_ratio: [0.2, 3.0], bearing_deg: [70.0, 110.0], climb_deg: [-5.0, 5.0]}
  crossing_right: {speed_ratio: [0.2, 3.0], bearing_deg: [-110.0, -70.0], climb_deg: [-5.0, 5.0]}
  overtaking:    {speed_ratio: [1.3, 3.0], bearing_deg: [-15.0, 15.0], climb_deg: [-5.0, 5.0]}
  oblique:       {speed_ratio: [0.2, 3.0], bearing_deg: [120.0, 150.0], mirror: true, climb_deg: [-5.0, 5.0]}
  climbing:      {speed_ratio: [0.2, 3.0], bearing_deg: [-180.0, 180.0], climb_deg: [20.0, 45.0]}
  descending:    {speed_ratio: [0.2, 3.0], bearing_deg: [-180.0, 180.0], climb_deg: [-45.0, -20.0]}
