"""Test harness shared by the three tiers.

``test/core``  plain Python, no ROS;
``test/nodes`` rclpy nodes in-process;
``test/graph`` several processes talking over DDS.

Every test run gets its own ROS domain (a free id, held by a lock file for
the run's lifetime) and DDS discovery limited to this machine, so parallel
runs never talk to each other.
"""

from __future__ import annotations

import fcntl
import os
import sys
from pathlib import Path

import numpy as np
import pytest

_DOMAIN_LOCK = None


def _claim_domain_id() -> int:
    """Lock /tmp/dexgrip-ros-domain-N.lock for the first free N in 1..50."""
    global _DOMAIN_LOCK
    for domain in range(1, 51):   # demo and benchmarks take 51..101 (compose.private_domain)
        handle = open(f"/tmp/dexgrip-ros-domain-{domain}.lock", "w")  # noqa: SIM115
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _DOMAIN_LOCK = handle
        return domain
    raise RuntimeError("no free ROS domain id in 1..50")


def pytest_configure(config: pytest.Config) -> None:
    os.environ["ROS_DOMAIN_ID"] = str(_claim_domain_id())
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    os.environ.setdefault("MPLBACKEND", "Agg")
    # Keep user data (XDG) of anything the tests start out of the real home.
    os.environ["XDG_DATA_HOME"] = str(Path(config.rootpath, ".pytest_cache", "xdg-data"))


@pytest.fixture
def ros_domain_id() -> int:
    return int(os.environ["ROS_DOMAIN_ID"])


def _check_png(path: Path, width: int, height: int, min_ink: float = 0.02) -> None:
    """``path`` decodes as a ``width`` x ``height`` PNG with something drawn on it.

    "Drawn": at least ``min_ink`` of the pixels are not background white, and they
    are not all one colour (a blank or a single-colour image fails).
    """
    import matplotlib.image

    img = matplotlib.image.imread(path)
    assert img.shape[:2] == (height, width), (path, img.shape)
    rgb = img[..., :3]
    ink = rgb.min(axis=2) < 0.9
    assert ink.mean() >= min_ink, f"{path}: only {ink.mean():.1%} of the pixels are drawn"
    assert len(np.unique(rgb[ink].round(2), axis=0)) > 3, f"{path}: a single colour"


@pytest.fixture
def check_png():
    """The figure check: ``check_png(path, width_px, height_px)``."""
    return _check_png
