"""Stand-ins for the parts of ROS 2 `launch` and `launch_ros` that launch_scripts/dvl_gapfill.launch.py
uses (neither is on PyPI), so scripts/colcon_check.py can run the launch file's
generate_launch_description() and see what it builds: each stand-in records its arguments, and
substitutions print as `Name(args)`. Only these names exist: a launch file using anything else
fails to import here, which is the point.
"""
import runpy
import sys
import types


class _Sub:
    """A substitution: remembers its arguments, prints as Name(args)."""

    def __init__(self, *args):
        self.args = args

    def __repr__(self):
        def show(a):
            return "".join(map(show, a)) if isinstance(a, list) else str(a)
        return f"{type(self).__name__}({', '.join(show(a) for a in self.args)})"

    __str__ = __repr__


class LaunchConfiguration(_Sub):
    pass


class PathJoinSubstitution(_Sub):
    pass


class FindPackageShare(_Sub):
    pass


class _Condition(_Sub):
    pass


class IfCondition(_Condition):
    pass


class UnlessCondition(_Condition):
    pass


class _Action:
    """An action: its kind and keyword arguments."""

    def __init__(self, *args, **kwargs):
        self.record = {"kind": type(self).__name__, "args": list(args), **kwargs}


class DeclareLaunchArgument(_Action):
    pass


class ExecuteProcess(_Action):
    pass


class Node(_Action):
    pass


class LaunchDescription:
    def __init__(self, entities):
        self.entities = list(entities)


def _install():
    """Puts the stand-in modules into sys.modules."""
    mods = {
        "launch": {"LaunchDescription": LaunchDescription},
        "launch.actions": {"DeclareLaunchArgument": DeclareLaunchArgument, "ExecuteProcess": ExecuteProcess},
        "launch.conditions": {"IfCondition": IfCondition, "UnlessCondition": UnlessCondition},
        "launch.substitutions": {"LaunchConfiguration": LaunchConfiguration, "PathJoinSubstitution": PathJoinSubstitution},
        "launch_ros": {},
        "launch_ros.actions": {"Node": Node},
        "launch_ros.substitutions": {"FindPackageShare": FindPackageShare},
    }
    for name, attrs in mods.items():
        m = types.ModuleType(name)
        m.__dict__.update(attrs)
        sys.modules[name] = m


def run_launch_file(path):
    """Runs the launch file at `path` against the stand-ins: its actions (dicts, declared arguments
    left out) and its declared arguments' defaults."""
    _install()
    ns = runpy.run_path(str(path))
    ld = ns["generate_launch_description"]()
    records = [e.record for e in ld.entities]
    args = {r["args"][0]: r.get("default_value") for r in records if r["kind"] == "DeclareLaunchArgument"}
    return {"actions": [r for r in records if r["kind"] != "DeclareLaunchArgument"], "args": args}
