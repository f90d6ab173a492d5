"""`dexgrip lift` and `dexgrip suite` through the composed graph (in this process): the JSON
keys users rely on, the tiny suite's results and summary, bad values in one line.

Determinism (same seed, same score twice) and the goal cases are
test/nodes/test_controller_node.py's; the demo's closed-loop lift (our controller) is
test_demo.py's.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dexgrip_ros.cli import main

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "config" / "suites" / "tiny.yaml"
LIFT_KEYS = {"lifted", "dropped", "released", "slip_events", "max_slip_fraction",
             "hold_safety_margin", "peak_grip_force_n", "mu_true", "mu_estimate",
             "time_to_liftoff_s", "phases"}


def _png_size(path):
    import matplotlib.image

    h, w = matplotlib.image.imread(path).shape[:2]
    return w, h


def test_lift_json_has_the_keys_and_plots(tmp_path, check_png, capfd):
    png = tmp_path / "lift.png"
    code = main(["lift", "--material", "wood", "--mass", "0.2", "--controller", "fixed_high",
                 "--hold", "0.5", "--seed", "5", "--json", "--plot", str(png)])
    out = json.loads(capfd.readouterr().out)
    assert code == 0, out
    assert LIFT_KEYS <= set(out)
    assert out["lifted"] and out["released"] and not out["dropped"]
    assert out["mu_true"] == {"thumb": 0.5, "finger": 0.5}
    assert out["peak_grip_force_n"] == pytest.approx(30.0)
    assert [p["name"] for p in out["phases"]][:2] == ["preload", "load"]
    assert out["controller"]["name"] == "fixed_high"
    # the ground truth's orientation reaches the scorer through the graph: 30 N on a
    # 200 g box rolls it between the round pads (the squeeze's couple grows with the
    # grip; in process the same lift turns it 76 deg): released, but scored tilted
    assert out["hold_max_tilt_deg"] is not None and out["hold_max_tilt_deg"] > 15.0
    assert out["tilted"]
    check_png(png, 900, 1200, min_ink=0.05)


def test_suite_on_the_tiny_file(tmp_path, check_png, capfd):
    png = tmp_path / "suite.png"
    code = main(["suite", str(TINY), "--controllers", "fixed_high,fixed_low", "--hold", "0.5",
                 "--json", "--plot", str(png)])
    out = json.loads(capfd.readouterr().out)
    assert code == 0
    assert out["objects"] == 2 and len(out["results"]) == 4
    assert {(r["object"], r["controller"]) for r in out["results"]} == {
        (o, c) for o in ("wood_suede_faces", "silk_500g") for c in ("fixed_high", "fixed_low")}
    s = out["summary"]
    assert set(s) == {"fixed_high", "fixed_low"}
    assert s["fixed_high"]["drops"] == 0 and s["fixed_high"]["lifts"] == 2

    def row(obj, ctl):
        return next(r for r in out["results"] if r["object"] == obj and r["controller"] == ctl)

    assert row("silk_500g", "fixed_high")["released"]
    # 3 N cannot hold 0.5 kg of silk (mu 0.35): GF_min = 4.9 N / 0.7 = 7 N
    low = row("silk_500g", "fixed_low")
    assert low["dropped"] or not low["lifted"]
    assert s["fixed_high"]["median_hold_safety_margin"] > 3.0
    two = row("wood_suede_faces", "fixed_low")
    assert two["mu_true"] == {"thumb": 0.5, "finger": 0.7} and two["unknown"]
    check_png(png, *_png_size(png))


@pytest.mark.parametrize("args,match", [
    (("lift", "--mass", "-1"), "mass_kg"),
    (("lift", "--height", "nan"), "--height must be finite"),
    (("lift", "--mu", "abc"), "--mu must be a number"),
    (("lift", "--com-offset", "1,2"), "--com-offset must be three numbers"),
    (("lift", "--material", "cheese"), "unknown material 'cheese'"),
    (("lift", "--height", "0.5"), "target_height_m must be in"),
    (("suite", "/nonexistent/suite.yaml"), "suite /nonexistent/suite.yaml"),
    (("suite", str(TINY), "--controllers", "magic"), "--controllers: unknown magic"),
])
def test_bad_values_are_one_line(args, match, capfd):
    assert main(list(args)) == 2
    lines = capfd.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and match in lines[0], lines


def test_a_second_lift_in_a_new_process_learns_from_the_persisted_memory(tmp_path):
    """Issue 10's learning: two `dexgrip lift` processes, one SQLite memory between them.

    The first lift knows nothing of suede (vision names it, memory has no record): it
    probes the weight with load bursts. The second starts from the remembered density
    and force ratio: no more slip events and an earlier lift-off.
    """
    import os
    import subprocess
    import sys

    db = tmp_path / "memory.sqlite3"
    runs = []
    for seed in (1, 2):
        proc = subprocess.run(
            [sys.executable, "-m", "dexgrip_ros.cli", "lift", "--material", "suede", "--mass",
             "0.3", "--hold", "0.3", "--seed", str(seed), "--memory", str(db), "--json"],
            capture_output=True, text=True, timeout=240, env=os.environ)
        assert proc.returncode == 0, proc.stderr[-2000:]
        runs.append(json.loads(proc.stdout))
    first, second = runs
    assert first["released"] and second["released"]
    assert not first["dropped"] and not second["dropped"]
    assert second["slip_events"] <= first["slip_events"]
    assert second["time_to_liftoff_s"] < first["time_to_liftoff_s"] - 0.2, (first, second)
    from dexgrip_ros.memory.store import MemoryStore

    with MemoryStore(db, readonly=True) as store:
        assert store.lookup("suede").lift_count == 2
