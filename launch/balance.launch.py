"""Launch the ZMP balance loop: plant_simulator, controller and (optionally) setpoint.

    ros2 launch zmp_balance balance.launch.py
    ros2 launch zmp_balance balance.launch.py namespace:=robot_a setpoint_value:=0.05
    ros2 launch zmp_balance balance.launch.py params_file:=/path/to/my.yaml use_setpoint:=false
    ros2 launch zmp_balance balance.launch.py engine:=mujoco    # rigid bodies, foot on the floor
    ros2 launch zmp_balance balance.launch.py command_interface:=position   # servo joints

Every node reads ``params_file`` (default: the package's config/zmp_balance.yaml); its
sections ``/**/controller`` etc. match the nodes in any namespace.
"""

from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

from launch import LaunchDescription


def generate_launch_description() -> LaunchDescription:
    namespace = LaunchConfiguration("namespace")
    params_file = LaunchConfiguration("params_file")
    use_setpoint = LaunchConfiguration("use_setpoint")
    setpoint_value = LaunchConfiguration("setpoint_value")
    engine = LaunchConfiguration("engine")
    command_interface = LaunchConfiguration("command_interface")
    default_params = PathJoinSubstitution(
        [FindPackageShare("zmp_balance"), "config", "zmp_balance.yaml"])

    return LaunchDescription([
        DeclareLaunchArgument("namespace", default_value="",
                              description="Namespace of the three nodes and their topics"),
        DeclareLaunchArgument("params_file", default_value=default_params,
                              description="ROS 2 parameter YAML for all nodes"),
        DeclareLaunchArgument("use_setpoint", default_value="true",
                              description="Start the setpoint node (zmp/reference publisher)"),
        DeclareLaunchArgument("setpoint_value", default_value="0.1",
                              description="Constant ZMP reference x of the setpoint node [m]"),
        DeclareLaunchArgument("engine", default_value="point_mass",
                              description="plant_simulator physics: point_mass or mujoco "
                                          "(docs/plant_simulator.md)"),
        DeclareLaunchArgument("command_interface", default_value="acceleration",
                              description="What the controller sends and the plant's joints "
                                          "take: acceleration, velocity or position "
                                          "(docs/command_interfaces.md)"),
        Node(package="zmp_balance", executable="plant_simulator", name="plant_simulator",
             namespace=namespace,
             parameters=[params_file, {"engine": engine, "command_interface": command_interface}],
             output="screen", emulate_tty=True),
        Node(package="zmp_balance", executable="controller", name="controller",
             namespace=namespace,
             parameters=[params_file, {"command_interface": command_interface}],
             output="screen", emulate_tty=True),
        Node(package="zmp_balance", executable="setpoint", name="setpoint",
             namespace=namespace, output="screen", emulate_tty=True,
             parameters=[params_file, {"profile": "constant",
                                       "value": ParameterValue(setpoint_value, value_type=float)}],
             condition=IfCondition(use_setpoint)),
    ])
