# The avoidance graph: one process per node. Read by both `svpc_launch` (this machine has no
# `ros2 launch`) and launch/avoidance_demo.launch.py (real installs), so the two cannot
# drift apart. `nodes` is the simulation graph (profile `sim`); `profiles` say how another
# deployment differs from it. `{feature_topic}` is filled from the scenario's sensor.mode:
# virtual → /sim/virtual_feature (the paper's virtual point), camera → /camera/feature.
nodes:
  - name: sim
    executable: svpc_sim_node
    module: spherical_vpc_ros.nodes.sim_node
    params: [sim.yaml]
    use_sim_time: false          # it publishes /clock
  - name: state_estimator
    executable: state_estimator
    module: spherical_vpc_ros.nodes.state_estimator
    params: [state_estimator.yaml]
  - name: feature_detector
    executable: feature_detector
    module: spherical_vpc_ros.nodes.feature_detector
    params: [feature_detector.yaml]
    remap: {image: /camera/image, detection: /camera/detection}
  - name: sphere_projector
    executable: sphere_projector
    module: spherical_vpc_ros.nodes.sphere_projector
    params: [sphere_projector.yaml]
    remap: {detection: /camera/detection, camera_info: /camera/camera_info,
            feature: /camera/feature}
  - name: vpc_avoider
    executable: vpc_avoider
    module: spherical_vpc_ros.nodes.vpc_avoider
    params: [vpc_avoider.yaml, "{scenario_vpc_params}"]
    remap: {feature: "{feature_topic}"}
  - name: lateral_controller
    executable: lateral_controller
    module: spherical_vpc_ros.nodes.lateral_controller
    params: [lateral_controller.yaml]
# Deployments. A profile may skip nodes, set use_sim_time for all, add parameter files
# (appended after each node's own; one file holds a section per node) and replace remaps.
profiles:
  sim:
    description: the closed-loop simulator flies a scenario; sim time from /clock
  mavros:
    description: >-
      onboard a real aircraft behind MAVROS (PX4 or ArduPilot): no simulator, wall time;
      pose and IMU from MAVROS, images from a camera driver, velocity setpoints to MAVROS;
      the command nodes start configured but inactive and stop commanding on stale state
    skip: [sim]
    use_sim_time: false
    params: [profiles/mavros.yaml]
    remap:
      state_estimator: {mocap/pose: /mavros/local_position/pose}
      feature_detector: {image: /camera/image_raw, detection: /camera/detection}
      sphere_projector: {detection: /camera/detection, camera_info: /camera/camera_info,
                         feature: /camera/feature, imu: /mavros/imu/data}
      vpc_avoider: {feature: /camera/feature,
                    autopilot/velocity_setpoint: /mavros/setpoint_velocity/cmd_vel}
      lateral_controller: {}
record:
  name: bag_recorder
  executable: bag_recorder
  module: spherical_vpc_ros.nodes.bag_recorder
  params: [bag_recorder.yaml]
  # Subscribed at start-up (before publishers exist), so nothing early is missed; other
  # topics are picked up by discovery.
  topics:
    /clock: rosgraph_msgs/msg/Clock
    /mocap/pose: geometry_msgs/msg/PoseStamped
    /imu: sensor_msgs/msg/Imu
    /camera/image: sensor_msgs/msg/Image
    /camera/camera_info: sensor_msgs/msg/CameraInfo
    /camera/detection: geometry_msgs/msg/PointStamped
    /camera/feature: geometry_msgs/msg/Vector3Stamped
    /sim/virtual_feature: geometry_msgs/msg/Vector3Stamped
    /sim/object: geometry_msgs/msg/PointStamped
    /sim/range: std_msgs/msg/Float64
    /sim/truth: nav_msgs/msg/Odometry
    /sim/done: std_msgs/msg/Bool
    /state: nav_msgs/msg/Odometry
    /vpc/setpoint: geometry_msgs/msg/TwistStamped
    /vpc/thrust: geometry_msgs/msg/WrenchStamped
    /vpc/cost: std_msgs/msg/Float64
    /vpc/mode: std_msgs/msg/String
    /vpc/solve_time_ms: std_msgs/msg/Float64
    /vpc/input_stamp: std_msgs/msg/Header
    /vpc/provenance: std_msgs/msg/Int64MultiArray
    /vpc/provenance_inputs: std_msgs/msg/String
    /vpc/predicted_path: nav_msgs/msg/Path
    /vpc/markers: visualization_msgs/msg/MarkerArray
    /sim/markers: visualization_msgs/msg/MarkerArray
    /autopilot/command: sensor_msgs/msg/JointState
    /autopilot/velocity_setpoint: geometry_msgs/msg/TwistStamped
    /autopilot/attitude_target: geometry_msgs/msg/PoseStamped
    /vpc/status: std_msgs/msg/String
    /lateral/status: std_msgs/msg/String
    /diagnostics: diagnostic_msgs/msg/DiagnosticArray
