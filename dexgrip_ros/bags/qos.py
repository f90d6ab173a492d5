"""QoS profiles as rosbag2 stores them (metadata version 9), without rclpy.

A profile is a plain dict with rosbag2's keys: ``history``, ``depth``,
``reliability``, ``durability``, ``deadline``, ``lifespan``, ``liveliness``,
``liveliness_lease_duration`` (each duration ``{sec, nsec}``) and
``avoid_ros_namespace_conventions``; policies are the rmw strings
(``reliable``, ``best_effort``, ``transient_local``, ...). Each MCAP channel
carries the list of its publishers' offered profiles as YAML under
``offered_qos_profiles``; ``metadata.yaml`` carries the same list.
"""

from __future__ import annotations

from typing import Any

import yaml

from dexgrip_ros.errors import UserError

#: rmw's "infinite" duration (RMW_DURATION_INFINITE) as rosbag2 writes it.
INFINITE = {"sec": 9223372036, "nsec": 854775807}
DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")
RELIABILITIES = ("reliable", "best_effort", "system_default", "best_available", "unknown")
DURABILITIES = ("volatile", "transient_local", "system_default", "best_available", "unknown")


def profile(reliability: str = "reliable", durability: str = "volatile",
            history: str = "unknown", depth: int = 0, liveliness: str = "automatic",
            **durations: dict[str, int]) -> dict[str, Any]:
    """A complete profile dict; durations default to infinite."""
    out: dict[str, Any] = {"history": history, "depth": int(depth), "reliability": reliability,
                           "durability": durability}
    for name in DURATIONS[:2]:
        out[name] = dict(durations.get(name, INFINITE))
    out["liveliness"] = liveliness
    out["liveliness_lease_duration"] = dict(durations.get("liveliness_lease_duration", INFINITE))
    out["avoid_ros_namespace_conventions"] = False
    return out


def duration_from_ns(ns: int) -> dict[str, int]:
    """Nanoseconds as rosbag2's ``{sec, nsec}``."""
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def duration_ns(value: dict[str, int]) -> int:
    return int(value["sec"]) * 1_000_000_000 + int(value["nsec"])


def dump(profiles: list[dict[str, Any]]) -> str:
    """The ``offered_qos_profiles`` YAML of a channel."""
    return yaml.safe_dump(list(profiles), sort_keys=False, default_flow_style=False)


def load(text: str) -> list[dict[str, Any]]:
    """Parse ``offered_qos_profiles``; UserError when it is not a list of profiles."""
    try:
        doc = yaml.safe_load(text) if text else []
    except yaml.YAMLError:
        raise UserError("offered_qos_profiles is not valid YAML") from None
    if not isinstance(doc, list) or not all(isinstance(p, dict) for p in doc):
        raise UserError("offered_qos_profiles must be a list of QoS profiles")
    return doc


def adapt(profiles: list[dict[str, Any]]) -> tuple[str, str]:
    """(reliability, durability) a reader needs to hear every publisher of a topic.

    rosbag2's rule: reliable only if every publisher offers reliable, transient
    local only if every publisher offers it; otherwise the weaker policy, which
    matches all of them. Without publishers: reliable, volatile.
    """
    if not profiles:
        return "reliable", "volatile"
    reliable = all(p.get("reliability") == "reliable" for p in profiles)
    latched = all(p.get("durability") == "transient_local" for p in profiles)
    return ("reliable" if reliable else "best_effort",
            "transient_local" if latched else "volatile")
