# Onboard overrides of the `mavros` profile (config/graph.yaml), after each node's own file.
vpc_avoider:
  ros__parameters:
    autostart: "inactive"            # configured and ready; the operator activates it
    on_stale_state: "stop"           # no state: no command, the autopilot's failsafe acts
    velocity_setpoint_frame: "local_enu"   # MAVROS setpoint_velocity/cmd_vel default frame
    world_frame_id: "map"
lateral_controller:
  ros__parameters:
    autostart: "inactive"
    on_stale_input: "stop"
    world_frame_id: "map"
