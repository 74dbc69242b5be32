"""Importing rospy with a one-line answer when ROS 1 is not there, and starting a node the forestnav way."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from forestnav.core.errors import ConfigError

HOW = (
    "ROS 1 is not importable here: install Debian's ros-core, python3-rospy and the message packages"
    " (scripts/ci-setup.sh does), and run forestnav from a venv made by /usr/bin/python3 -m venv"
    " --system-site-packages (see the README's ROS section)"
)


def import_rospy() -> Any:
    try:
        import rospy

        from forestnav.ros import messages  # noqa: F401  (the message packages, checked now, not at the first tick)
    except ImportError as err:
        raise ConfigError(f"{HOW} ({err})") from None
    return rospy


def init_node(rospy: Any, name: str, remaps: Sequence[str]) -> None:
    """Start the node; `remaps` are ROS's `from:=to` arguments. Signals stay forestnav's (Ctrl-C, SIGTERM)."""
    bad = [r for r in remaps if ":=" not in r]
    if bad:
        raise ConfigError(f"{bad[0]!r}: a remapping is FROM:=TO (a topic, or __name/__ns/_param)")
    import rosgraph

    if not rosgraph.is_master_online():
        raise ConfigError(f"no ROS master at {rosgraph.get_master_uri()}: start roscore, or set ROS_MASTER_URI")
    rospy.init_node(name, argv=["forestnav", *remaps], anonymous=False, disable_signals=True)
