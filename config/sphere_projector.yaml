# Parameters of the sphere_projector node (ROS 2 form). Units SI, angles in radians.
# ros2 run spherical_vpc_ros <executable> --ros-args --params-file sphere_projector.yaml
# Generated from the node's schema: python -m spherical_vpc_ros.nodes.schemas
sphere_projector:
  ros__parameters:
    # largest |t_image − t_attitude| accepted [s] (range 0 … 5)
    attitude_tolerance_s: 0.05
    # frame of the published feature
    frame_id: "base_stabilized"
    mount:
      # optical axis azimuth in the body x–y plane, from forward towards the right wing [rad] (range -3.14159 … 3.14159)
      azimuth: 2.35619449
      # optical axis above the body x–y plane [rad] (range -1.5708 … 1.5708)
      elevation: 0.0
      # image rotation about the optical axis [rad] (range -3.14159 … 3.14159)
      roll: 0.0
