"""`dexgrip lift` and `dexgrip suite` through the composed graph: the JSON keys users rely
on, the same seed giving the same JSON, the tiny suite's summary, bad values in one line."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "config" / "suites" / "tiny.yaml"
LIFT_KEYS = {"lifted", "dropped", "released", "slip_events", "max_slip_fraction",
             "hold_safety_margin", "peak_grip_force_n", "mu_true", "mu_estimate",
             "time_to_liftoff_s", "phases"}


def dexgrip(*args: str, timeout: float = 240.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "dexgrip_ros.cli", *args],
                          capture_output=True, text=True, timeout=timeout)


def test_lift_json_has_the_keys_and_plots(tmp_path, check_png):
    """One lift through the composed graph; determinism is test/nodes/test_controller_node's."""
    png = tmp_path / "lift.png"
    a = dexgrip("lift", "--material", "wood", "--mass", "0.2", "--controller", "fixed_high",
                "--hold", "0.5", "--seed", "5", "--json", "--plot", str(png))
    assert a.returncode == 0, a.stdout + a.stderr
    out = json.loads(a.stdout)
    assert LIFT_KEYS <= set(out)
    assert out["lifted"] and out["released"] and not out["dropped"]
    assert out["mu_true"] == {"thumb": 0.5, "finger": 0.5}
    assert out["peak_grip_force_n"] == pytest.approx(30.0)
    assert [p["name"] for p in out["phases"]][:2] == ["preload", "load"]
    assert out["controller"]["name"] == "fixed_high"
    check_png(png, 900, 1200, min_ink=0.05)


def test_suite_on_the_tiny_file(tmp_path, check_png):
    png = tmp_path / "suite.png"
    proc = dexgrip("suite", str(TINY), "--controllers", "fixed_high,fixed_low", "--hold", "0.5",
                   "--json", "--plot", str(png))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = json.loads(proc.stdout)
    assert out["objects"] == 3 and len(out["results"]) == 6
    assert {(r["object"], r["controller"]) for r in out["results"]} == {
        (o, c) for o in ("wood_200g", "silk_500g", "wood_suede_faces")
        for c in ("fixed_high", "fixed_low")}
    s = out["summary"]
    assert set(s) == {"fixed_high", "fixed_low"}
    assert s["fixed_high"]["drops"] == 0 and s["fixed_high"]["success"] >= 2
    wood_high = next(r for r in out["results"]
                     if r["object"] == "wood_200g" and r["controller"] == "fixed_high")
    assert wood_high["released"] and wood_high["outcome"] == "released"
    # 3 N holds 0.5 kg of silk (mu 0.35) nowhere near: GF_min = 4.9 N / 0.7 = 7 N
    silk_low = next(r for r in out["results"]
                    if r["object"] == "silk_500g" and r["controller"] == "fixed_low")
    assert silk_low["dropped"] or not silk_low["lifted"]
    assert s["fixed_high"]["median_hold_safety_margin"] > 3.0
    two = next(r for r in out["results"] if r["object"] == "wood_suede_faces")
    assert two["mu_true"] == {"thumb": 0.5, "finger": 0.7} and two["unknown"]
    check_png(png, *_png_size(png))


def _png_size(path):
    import matplotlib.image

    h, w = matplotlib.image.imread(path).shape[:2]
    return w, h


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
def test_bad_values_are_one_line(args, match):
    proc = dexgrip(*args, timeout=60)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and match in lines[0], proc.stderr
