"""The rclpy side shared by the recorder and replay: types and QoS.

Kept apart from the ROS-free core so the writer, reader and repair run (and
are tested) without rclpy.
"""

from __future__ import annotations

import importlib
from typing import Any

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from dexgrip_ros.bags import qos as qos_yaml
from dexgrip_ros.bags.definitions import split_type
from dexgrip_ros.errors import UserError


def message_class(type_name: str):
    """The Python class of ``pkg/msg/Type``; UserError when it is not installed here."""
    try:
        package, name = split_type(type_name)
    except UserError:
        raise UserError(f"'{type_name}' is not a message type") from None
    try:
        cls = getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError):
        raise UserError(f"message type {type_name} is not installed here") from None
    return cls


def _policy(value) -> str:
    return value.name.lower()


def offered_profile(qos: QoSProfile) -> dict[str, Any]:
    """An endpoint's QoS (``TopicEndpointInfo.qos_profile``) as rosbag2 stores it."""
    return qos_yaml.profile(
        reliability=_policy(qos.reliability), durability=_policy(qos.durability),
        history=_policy(qos.history), depth=int(qos.depth), liveliness=_policy(qos.liveliness),
        deadline=qos_yaml.duration_from_ns(qos.deadline.nanoseconds),
        lifespan=qos_yaml.duration_from_ns(qos.lifespan.nanoseconds),
        liveliness_lease_duration=qos_yaml.duration_from_ns(
            qos.liveliness_lease_duration.nanoseconds))


def reader_qos(profiles: list[dict[str, Any]], depth: int) -> QoSProfile:
    """The subscription QoS that hears every publisher offering ``profiles``."""
    reliability, durability = qos_yaml.adapt(profiles)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy[reliability.upper()],
                      durability=DurabilityPolicy[durability.upper()])


def writer_qos(profiles: list[dict[str, Any]], depth: int) -> QoSProfile:
    """The publisher QoS that replays a topic as it was offered.

    The first profile's reliability, durability, deadline, lifespan and
    liveliness, with keep-last ``depth``.
    """
    if not profiles:
        return QoSProfile(depth=depth)
    p = profiles[0]

    def policy(enum, key: str, default):
        try:
            value = enum[str(p.get(key, "")).upper()]
        except KeyError:
            return default
        return default if value.name == "UNKNOWN" else value

    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                     reliability=policy(ReliabilityPolicy, "reliability",
                                        ReliabilityPolicy.RELIABLE),
                     durability=policy(DurabilityPolicy, "durability",
                                       DurabilityPolicy.VOLATILE),
                     liveliness=policy(LivelinessPolicy, "liveliness",
                                       LivelinessPolicy.AUTOMATIC))
    for key in ("deadline", "lifespan", "liveliness_lease_duration"):
        try:
            ns = qos_yaml.duration_ns(p[key])
        except (KeyError, TypeError, ValueError):
            continue
        if ns < qos_yaml.duration_ns(qos_yaml.INFINITE):
            setattr(qos, key, Duration(nanoseconds=ns))
    return qos
