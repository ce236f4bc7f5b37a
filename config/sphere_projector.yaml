# Parameters of the sphere_projector node (ROS 2 form). Units SI, angles in radians.
# ros2 run spherical_vpc_ros <executable> --ros-args --params-file sphere_projector.yaml
# Generated from the node's schema: python -m spherical_vpc_ros.nodes.schemas
sphere_projector:
  ros__parameters:
    # largest |t_image − t_attitude| accepted [s] (range 0 … 5)
    attitude_tolerance_s: 0.05
    # names of the rig's cameras (topics c/detection, c/camera_info, c/feature); [''] = one camera on detection, camera_info, mounted by mount.* (read-only)
    cameras: [""]
    # IMU rate below half of this is degraded [Hz] (range 0 … 10000)
    expected_imu_hz: 20.0
    # frame of the published feature
    frame_id: "base_stabilized"
    # rejections this recent make the node degraded [s] (range 0.1 … 600)
    health_window_s: 5.0
    # azimuth, elevation, roll of each named camera's mount, 3 numbers a camera (as mount.*) [rad]
    rig_mounts: [0.0, 0.0, 0.0]
    mount:
      # optical axis azimuth in the body x–y plane, from forward towards the right wing (0: looking ahead; the paper's camera: 3π/4) [rad] (range -3.14159 … 3.14159)
      azimuth: 0.0
      # optical axis above the body x–y plane [rad] (range -1.5708 … 1.5708)
      elevation: 0.0
      # image rotation about the optical axis [rad] (range -3.14159 … 3.14159)
      roll: 0.0
