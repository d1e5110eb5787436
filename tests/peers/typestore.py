"""The rosbags type store the Python peers share: rosbags' built-in ROS 2 Humble
types plus the .msg texts of `ROOT/msg/msg/` (dvl_gapfill_msgs) and
`ROOT/tests/data/msg_defs/` (marine_acoustic_msgs, dvl_msgs)."""

from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore


def make_store(repo: Path):
    """A Humble type store with this project's input and output message types registered."""
    ts = get_typestore(Stores.ROS2_HUMBLE)
    types = {}
    ours = repo / "msg" / "msg"
    for name in ("DvlBeams", "GapFillStatus"):
        types.update(get_types_from_msg((ours / f"{name}.msg").read_text(), f"dvl_gapfill_msgs/msg/{name}"))
    ext = repo / "tests" / "data" / "msg_defs"
    for pkg, name in (("marine_acoustic_msgs", "Dvl"), ("dvl_msgs", "DVLBeam"), ("dvl_msgs", "DVL")):
        types.update(get_types_from_msg((ext / pkg / "msg" / f"{name}.msg").read_text(), f"{pkg}/msg/{name}"))
    ts.register(types)
    return ts
