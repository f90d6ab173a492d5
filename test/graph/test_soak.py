"""``dexgrip soak``: lifts back to back, per-node RSS/CPU, latency, hangs; a swapped driver."""

from __future__ import annotations

import pytest

from dexgrip_ros.graph.soak import LiftContext, plot_soak, run_soak

TICKS = 30      # a lift cut short: the soak's bookkeeping, not the lift, is under test


def test_soak_lifts_random_objects_through_a_swapped_driver_and_samples_the_graph(tmp_path):
    from dexgrip_ros.control.scripted import lift_command

    seen = []

    def short_driver(ctx: LiftContext, spec) -> dict:
        seen.append(spec)
        for k in range(TICKS):
            ctx.step(lift_command(k * ctx.samples_per_tick * ctx.dt, spec))
        return {"driven_by": "short"}

    res = run_soak(600.0, mode="composed", seed=4, sample_s=0.2, max_lifts=3,
                   driver=short_driver)
    assert res["lifts"] == 3 and res["hangs"] == 0 and res["errors"] == 0, res["error_events"]
    assert res["driver"] == "short_driver" and len(seen) == 3
    recs = res["lift_records"]
    assert [r["driven_by"] for r in recs] == ["short"] * 3
    assert all(r["ticks"] == TICKS and r["tick_ms_p99"] >= r["tick_ms_median"] > 0 for r in recs)
    assert [r["material"] for r in recs] == [s.material.name for s in seen]
    assert len({(r["material"], r["mass_kg"]) for r in recs}) == 3      # varied objects
    assert res["ticks"] == 3 * TICKS
    graph = res["nodes"]["graph"]                    # composed: one process is the graph
    assert graph["rss_mb_end"] > 50 and graph["cpu_pct_mean"] > 0
    assert len(res["samples"]) >= 2
    png = plot_soak(res, tmp_path / "soak.png")
    assert png.stat().st_size > 10_000


def test_a_tick_over_the_bound_is_a_hang_and_the_soak_goes_on():
    from dexgrip_ros.control.scripted import lift_command

    def driver(ctx, spec):
        for k in range(5):
            ctx.step(lift_command(k * ctx.samples_per_tick * ctx.dt, spec))
        return {}

    res = run_soak(600.0, mode="composed", seed=5, hang_s=1e-6, sample_s=0.5, max_lifts=2,
                   driver=driver)
    assert res["lifts"] == 2 and res["errors"] == 0
    assert res["hangs"] == 10                      # every tick took longer than 1 us
    assert all(h["kind"] == "late" and "bound 1e-06 s" in h["error"]
               for h in res["hang_events"])
    assert [r["hangs"] for r in res["lift_records"]] == [5, 5]


@pytest.mark.parametrize("args, message", [
    (["--duration", "0"], "--duration: expected a number in (0"),
    (["--minutes", "nan"], "--minutes: expected a number"),
    (["--duration", "5", "--minutes", "1"], "not allowed with argument"),
    (["--composed", "--processes"], "not allowed with argument"),
    (["--plot", "soak.txt", "--duration", "1"], "--plot expects a .png path"),
])
def test_bad_soak_arguments_are_one_line(args, message, capsys, tmp_path, monkeypatch):
    from dexgrip_ros.cli import main

    monkeypatch.chdir(tmp_path)
    try:
        rc = main(["soak", *args])
    except SystemExit as exc:          # argparse's usage errors
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == 2, err
    assert message in err and len(err.strip().splitlines()) == 1, err


def test_a_closed_loop_soak_lifts_through_the_lift_action_and_counts_outcomes():
    res = run_soak(600.0, mode="composed", seed=6, sample_s=0.5, max_lifts=2,
                   driver="closed-loop")
    assert res["driver"] == "closed-loop"
    assert res["lifts"] == 2 and res["hangs"] == 0 and res["errors"] == 0, res["error_events"]
    recs = res["lift_records"]
    assert all(r["outcome"] in ("released", "dropped", "not_lifted", "aborted") for r in recs)
    assert sum(res["outcomes"].values()) == 2 and res["dropped"] <= 2
    # a tick is one GraspState to the next: every tick of the lift but the first timed
    assert all(r["ticks"] > 100 and r["tick_ms_p99"] >= r["tick_ms_median"] > 0 for r in recs)
    assert all(r["lifted"] == (r["lift_height_mm"] >= 10.0) for r in recs)
    assert res["nodes"]["graph"]["rss_mb_end"] > 50


def test_an_unknown_soak_driver_is_one_line():
    from dexgrip_ros.errors import UserError

    with pytest.raises(UserError, match="driver must be one of scripted, closed-loop"):
        run_soak(1.0, driver="telepathy")
