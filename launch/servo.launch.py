"""``ros2 launch ifoadrc_ros servo.launch.py`` (ROS installs with ros2launch; here use ``ifoadrc stack``).

Arguments: ``params_file`` (default: the package's config/servo_section6.yaml), ``namespace``,
``timing`` (lockstep | realtime), ``record`` (bag directory; empty: no recorder).
Same processes as ``ifoadrc stack``: plant, controller (and recorder), one process each; with a
namespace NS every node's ``/clock`` is remapped to ``/NS/clock``.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution, PythonExpression
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description() -> LaunchDescription:
    params = LaunchConfiguration("params_file")
    namespace = LaunchConfiguration("namespace")
    timing = LaunchConfiguration("timing")
    record = LaunchConfiguration("record")
    recording = PythonExpression(["'", record, "' != ''"])
    # a namespaced stack keeps its own clock (/NS/clock), as `ifoadrc stack --namespace` does
    clock = [("/clock", PythonExpression(["'/' + '", namespace, "'.strip('/') + '/clock' if '", namespace,
                                          "'.strip('/') else '/clock'"]))]
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=PathJoinSubstitution(
            [FindPackageShare("ifoadrc_ros"), "config", "servo_section6.yaml"])),
        DeclareLaunchArgument("namespace", default_value=""),
        DeclareLaunchArgument("timing", default_value="lockstep", choices=["lockstep", "realtime"]),
        DeclareLaunchArgument("record", default_value=""),
        Node(package="ifoadrc_ros", executable="recorder", name="recorder", namespace=namespace,
             parameters=[{"output": record}], remappings=clock, output="screen", condition=IfCondition(recording)),
        Node(package="ifoadrc_ros", executable="plant", name="plant", namespace=namespace, output="screen",
             remappings=clock,
             parameters=[params, {"timing": timing,
                                  "min_subscribers": PythonExpression(["2 if ", recording, " else 1"]),
                                  "start_on": PythonExpression(["'recorder/ready' if ", recording, " else ''"])}]),
        Node(package="ifoadrc_ros", executable="controller", name="controller", namespace=namespace,
             parameters=[params], remappings=clock, output="screen"),
    ])
