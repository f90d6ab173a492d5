"""The in-process suite's memory: read and written the way controller_node does."""

from __future__ import annotations

from pathlib import Path

import pytest

from dexgrip_ros.control.api import RELEASED, LiftReport
from dexgrip_ros.control.insuite import prior_from_store, remember
from dexgrip_ros.core.sensing import ObjectPercept
from dexgrip_ros.memory import MemoryStore


def _percept(material: str) -> ObjectPercept:
    return ObjectPercept("wood_block", material, (0.05, 0.04, 0.08), 0.0, (0.0, 0.0, 0.04))


def test_memory_round_trip_as_controller_node(tmp_path):
    store = MemoryStore(tmp_path / "m.sqlite3")
    try:
        assert prior_from_store(store, _percept("wood")).force_ratio is None
        rep = LiftReport(RELEASED, lifted=True, released=True,
                         memory={"material": "wood", "density_kg_m3": 600.0,
                                 "force_ratio": 2.0, "friction": 0.5},
                         last_object={"visual_id": "wood_block", "material": "wood",
                                      "force_ratio_thumb": 2.0, "force_ratio_finger": 2.2,
                                      "weight_n": 1.9})
        remember(store, rep)
        prior = prior_from_store(store, _percept("wood"))
        assert prior.density_kg_m3 == pytest.approx(600.0)
        assert prior.force_ratio == pytest.approx(2.0)
        assert prior.last_visual_id == "wood_block"
        assert prior.last_force_ratio == pytest.approx((2.0, 2.2))
        # an unknown material: no long-term record, the last object still
        unknown = prior_from_store(store, _percept("unknown"))
        assert unknown.force_ratio is None and unknown.last_weight_n == pytest.approx(1.9)
    finally:
        store.close()


@pytest.mark.slow
def test_json_on_stdout_is_the_json_alone(capsys):
    """``--json`` output pipes into jq: the summary table goes to stderr."""
    import json

    from dexgrip_ros.control.insuite import main

    suite = Path(__file__).resolve().parents[3] / "config" / "suites" / "standard.yaml"
    assert main([str(suite), "--only", "wood_200g", "--json"]) == 0
    out, err = capsys.readouterr()
    doc = json.loads(out)
    assert [r["object"] for r in doc["results"]] == ["wood_200g"]
    assert doc["summary"]["phase"]["success"] == 1
    assert "success" in err   # the table's header
