"""Fuzz tier: hostile message and request streams against nodes in-process.

``DEXGRIP_FUZZ_N`` sets the messages per topic (requests per service): a fast
seeded subset by default (part of ``make test``); ``make fuzz`` runs 10 000.
The in-process harness (``ros`` fixture) is the nodes tier's own.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))   # rosfuzz, for the fuzz tests

_spec = importlib.util.spec_from_file_location(
    "dexgrip_test_nodes_conftest", Path(__file__).resolve().parents[1] / "nodes" / "conftest.py")
_nodes = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_nodes)
ros = _nodes.ros            # the same in-process harness as test/nodes


@pytest.fixture
def fuzz_n() -> int:
    """Messages per topic / requests per service for this run."""
    return int(os.environ.get("DEXGRIP_FUZZ_N", "150"))
