"""`dexgrip suite --faults` through the composed graph (one graph per condition): a row per
condition, the fault reaching the graph (dead taxels zero at the controller's inputs are
test/nodes/test_fault_params.py's), bad values in one line before any graph starts."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dexgrip_ros.cli import main

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "config" / "suites" / "tiny.yaml"


def test_a_fault_suite_through_the_graph_gives_a_row_per_condition(tmp_path, capfd):
    faults = tmp_path / "f.yaml"
    faults.write_text("conditions:\n- {name: baseline}\n"
                      "- {name: half_dead, dead_taxels: 0.5, phase: {k_mec: 0.8}}\n")
    code = main(["suite", str(TINY), "--faults", str(faults), "--limit", "1", "--hold", "0.3",
                 "--json"])
    out = json.loads(capfd.readouterr().out)
    assert code == 0
    assert list(out["summary"]) == ["baseline", "half_dead"] and out["mode"] == "composed"
    assert out["conditions"]["half_dead"] == "50% dead taxels, k_mec=0.8"
    assert [(r["condition"], r["object"]) for r in out["results"]] == [
        ("baseline", "wood_suede_faces"), ("half_dead", "wood_suede_faces")]
    assert all(r["lifted"] is not None for r in out["results"])


@pytest.mark.parametrize("args,match", [
    (("--faults", "/nonexistent.yaml"), "faults /nonexistent.yaml"),
    (("--faults", str(ROOT / "config/faults/tiny.yaml"), "--controllers", "oracle"),
     "phase controller only"),
    (("--in-process",), "needs --faults"),
    (("--faults", str(ROOT / "config/faults/tiny.yaml"), "--in-process", "--jobs", "0"),
     "--jobs must be in"),
])
def test_bad_fault_options_are_one_line(args, match, capfd):
    assert main(["suite", str(TINY), *args]) == 2
    lines = capfd.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and match in lines[0], lines
