"""ROS 2 launch file (real installs): the same graph as `svpc_launch`, from config/graph.yaml.

    ros2 launch spherical_vpc_ros avoidance_demo.launch.py scenario:=fig5 record:=true
    ros2 launch spherical_vpc_ros avoidance_demo.launch.py sim:=false profile:=mavros

Nodes, parameter files, remaps and use_sim_time come from the shared graph description via
spherical_vpc_ros.nodes.graph, so this file and the project launcher cannot drift apart.
``sim:=false`` starts an onboard profile (default ``mavros``) without the simulator.
"""

from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from spherical_vpc_ros.nodes.graph import graph_nodes, profile_nodes
from spherical_vpc_ros.sim.report import default_scenario_dir
from spherical_vpc_ros.sim.scenario import load_scenario


def _nodes(context):
    name = LaunchConfiguration("scenario").perform(context)
    out = Path(LaunchConfiguration("out").perform(context))
    record = LaunchConfiguration("record").perform(context).lower() == "true"
    sim = LaunchConfiguration("sim").perform(context).lower() == "true"
    profile = LaunchConfiguration("profile").perform(context)
    if not sim and profile == "sim":
        profile = "mavros"
    if sim and profile != "sim":
        raise RuntimeError(f"profile:={profile} runs without the simulator: add sim:=false")
    bag_dir = out / "bag" if record else None
    if sim:
        path = Path(name) if name.endswith(".yaml") else default_scenario_dir() / f"{name}.yaml"
        launches = graph_nodes(load_scenario(path), path, out, bag_dir=bag_dir)
    else:
        launches = profile_nodes(profile, bag_dir=bag_dir)
    actions = []
    for n in launches:
        parameters = [str(p) for p in n.params]
        parameters.append({"use_sim_time": n.use_sim_time, **n.overrides})
        actions.append(Node(package="spherical_vpc_ros", executable=n.executable, name=n.name,
                            parameters=parameters, remappings=list(n.remap.items()),
                            output="screen"))
    return actions


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value="fig5"),
        DeclareLaunchArgument("out", default_value="runs/launch"),
        DeclareLaunchArgument("record", default_value="true"),
        DeclareLaunchArgument("sim", default_value="true",
                              description="start the simulator (false: onboard)"),
        DeclareLaunchArgument("profile", default_value="sim",
                              description="deployment in config/graph.yaml (mavros onboard)"),
        OpaqueFunction(function=_nodes),
    ])
