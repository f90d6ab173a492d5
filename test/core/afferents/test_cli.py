"""The afferent sub-commands of ``dexgrip``: JSON fields users rely on, one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from dexgrip_ros.cli import main


def test_bench_afferents_json(capsys):
    rc = main(["bench", "afferents", "--json", "--units", "300,1000", "--duration", "0.05",
               "--repeats", "1"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    res = out["results"]
    assert [r["units"] for r in res] == [pytest.approx(300, rel=0.02),
                                        pytest.approx(1000, rel=0.02)]
    for r in res:
        assert r["real_time_factor"] > 0 and r["unit_steps_per_s"] > 0


def test_experiment_afferent_signatures_json_and_plot(tmp_path, capsys):
    pytest.importorskip("dexgrip_ros.sim.lift", reason="simulator not available")
    fig = tmp_path / "sig.png"
    rc = main(["experiment", "afferent-signatures", "--json", "--plot", str(fig), "--seed", "1"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert fig.exists()
    ev = {e["event"]: e for e in out["events"]}
    assert set(ev) == {"contact", "loading", "liftoff", "hold", "slip", "table_contact",
                       "release"}
    for e in ev.values():
        assert e["duration_s"] > 0 and set(e["counts"]) == {"FA_I", "SA_I", "FA_II", "SA_II"}


@pytest.mark.parametrize("args", [
    ["experiment", "afferent-signatures", "--seed", "-1"],
    ["experiment", "afferent-signatures", "--plot", "x.jpg"],
    ["bench", "afferents", "--units", "ten"],
    ["bench", "afferents", "--block", "0"],
])
def test_bad_arguments_are_one_line_errors(args):
    proc = subprocess.run([sys.executable, "-m", "dexgrip_ros.cli", *args],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = [ln for ln in proc.stderr.strip().splitlines() if "pybullet build time" not in ln]
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
