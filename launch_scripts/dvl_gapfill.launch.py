"""Starts the dvl_gapfill node with the parameters file and a preset.

Installed by `colcon build` (share/dvl_gapfill/launch), as a package:
    ros2 launch dvl_gapfill dvl_gapfill.launch.py [preset:=water_linked_a50]
starts `Node(package="dvl_gapfill", executable="dvl_gapfill")` with the files of
FindPackageShare("dvl_gapfill")/config. From the source tree, by path (a plain `cargo build`):
    ros2 launch launch_scripts/dvl_gapfill.launch.py [bin:=...] [preset:=water_linked_a50]
starts the binary with ExecuteProcess and the files of the source tree's config/.
`from_package:=true|false` chooses; the default is true where this file is installed.
Either way the node parses `--ros-args` itself like rcl does.
"""
import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution

PACKAGE = "dvl_gapfill"
EXECUTABLE = "dvl_gapfill"
HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
# installed: <prefix>/share/dvl_gapfill/launch/ with package.xml in <prefix>/share/dvl_gapfill
INSTALLED = os.path.basename(HERE) == "launch" and os.path.isfile(os.path.join(ROOT, "package.xml"))


def package_node(preset):
    """The node as a ROS 2 package: its executable and its share/ config (FindPackageShare)."""
    from launch_ros.actions import Node
    from launch_ros.substitutions import FindPackageShare

    share = FindPackageShare(PACKAGE)
    return Node(
        package=PACKAGE, executable=EXECUTABLE, name="dvl_gapfill", output="screen",
        arguments=["node"],
        parameters=[PathJoinSubstitution([share, "config", "params.yaml"]),
                    PathJoinSubstitution([share, "config", "presets", [preset, ".yaml"]])],
        condition=IfCondition(LaunchConfiguration("from_package")))


def path_node(preset):
    """The node by path: the binary of `bin:=` and the source tree's config/."""
    preset_file = PathJoinSubstitution([ROOT, "config", "presets", [preset, ".yaml"]])
    return ExecuteProcess(
        cmd=[LaunchConfiguration("bin"), "node", "--ros-args",
             "-r", "__node:=dvl_gapfill",
             "--params-file", os.path.join(ROOT, "config", "params.yaml"),
             "--params-file", preset_file],
        output="screen",
        condition=UnlessCondition(LaunchConfiguration("from_package")))


def generate_launch_description():
    """Both forms; `from_package` chooses one."""
    args = [
        DeclareLaunchArgument(
            "from_package", default_value="true" if INSTALLED else "false",
            description="start the installed package's executable (true) or the binary of bin:= (false)"),
        DeclareLaunchArgument(
            "bin", default_value=os.path.join(ROOT, "target", "release", "dvl_gapfill"),
            description="by path: the dvl_gapfill binary"),
        DeclareLaunchArgument(
            "preset", default_value="teledyne_workhorse",
            description="config/presets/<preset>.yaml"),
    ]
    preset = LaunchConfiguration("preset")
    actions = [path_node(preset)]
    try:
        actions.append(package_node(preset))
    except ImportError:
        # launch_ros missing (a bare `launch` install): only the by-path form
        pass
    return LaunchDescription(args + actions)
