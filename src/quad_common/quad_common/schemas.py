"""The ROS 2 message definitions of the graph's types, as text: what a bag's MCAP schema records hold and
what the live bridge advertises to Foxglove clients.

The text is the ``ros2msg`` form rosbag2's MCAP writer stores (and foxglove_bridge advertises): the
type's own ``.msg`` definition, then every type it depends on, each after a line of 80 ``=`` and a
``MSG: pkg/Type`` line. It comes from one rosbags type store of ROS 2 Jazzy, so the recorder
(quad_recording.bag, through the rosbags writer) and the bridge (quad_viz.bridge, through
:func:`message_definition`) produce the same bytes for the same type; a test holds them to it.

rosbags is a pure-Python library; it is imported only when one of these functions runs.
"""

from __future__ import annotations

from pathlib import Path


def typestore():
    """The rosbags type store of Jazzy (its RIHS01 hashes equal those of the installed interfaces)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def register_installed_type(store, type_name: str) -> None:
    """Add ``type_name`` from the installed ``share/<pkg>/msg/<Type>.msg`` if rosbags lacks it.

    Its dependencies must already be known to the store (true for anything built on common_interfaces).
    """
    from rosbags.typesys import get_types_from_msg

    pkg, _, name = type_name.split("/")
    path = None
    try:
        from ament_index_python.packages import get_package_share_directory

        path = Path(get_package_share_directory(pkg)) / "msg" / f"{name}.msg"
    except Exception:
        pass
    if path is None or not path.is_file():
        raise KeyError(f"message type {type_name} is neither in the rosbags Jazzy store nor installed")
    store.register(get_types_from_msg(path.read_text(), type_name))


def message_definition(type_name: str, store=None) -> str:
    """The ``ros2msg`` schema text of ``type_name`` (``pkg/msg/Type``), exactly as the rosbags writer puts
    it into a bag's MCAP schema record (it calls the same ``generate_msgdef``).

    Raises:
        KeyError: the type is neither in the Jazzy store nor installed.
    """
    store = store if store is not None else typestore()
    if type_name not in store.fielddefs:
        register_installed_type(store, type_name)
    return store.generate_msgdef(type_name, ros_version=2)[0]
