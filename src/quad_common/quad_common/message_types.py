"""The Python message class of a ROS interface name (and of a topic of quad_common.topics)."""

from __future__ import annotations

from quad_common.topics import Topic


def message_class(type_name: str):
    """The Python class of a ROS interface name, e.g. 'nav_msgs/msg/Odometry'.

    Raises:
        LookupError: the name is not ``pkg/msg/Type``, or no installed package provides it.
    """
    import importlib

    parts = type_name.split("/")
    if len(parts) != 3 or not all(parts):
        raise LookupError(f"{type_name!r} is not a ROS interface name (pkg/msg/Type)")
    package, kind, name = parts
    try:
        return getattr(importlib.import_module(f"{package}.{kind}"), name)
    except (ImportError, AttributeError):
        raise LookupError(f"message type {type_name} is not installed (no Python module {package}.{kind} "
                          f"with {name})") from None


def messages_type(topic: Topic):
    """The message class of a topic's type name."""
    return message_class(topic.type_name)
