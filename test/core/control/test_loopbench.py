"""bench loop's latency arithmetic on synthetic arrival stamps (no ROS)."""

import pytest

from dexgrip_ros.control.loopbench import _stats, latencies


def test_latencies_per_hop_and_end_to_end():
    # tick k: taxels at 10k ms (thumb) and 10k+0.5 ms (finger), spikes +2 ms, slip +3 ms,
    # the command of tick k+1 at 10k + 4 ms
    arr = {"command": {k: 10.0 * (k - 1) + 4.0 for k in range(1, 6)} | {0: -10.0}}
    for d, off in (("thumb", 0.0), ("finger", 0.5)):
        arr[f"taxels/{d}"] = {k: 10.0 * k + off for k in range(5)}
        arr[f"spikes/{d}"] = {k: 10.0 * k + 2.0 + off for k in range(5)}
        arr[f"slip/{d}"] = {k: 10.0 * k + 3.0 + off for k in range(5)}
    arr = {n: {k: v * 1e-3 for k, v in m.items()} for n, m in arr.items()}
    lat = latencies(arr, 5, estimates=True)
    assert lat["e2e"] == pytest.approx([4e-3] * 5)
    assert lat["afferent"] == pytest.approx([2e-3] * 5)
    assert lat["estimator"] == pytest.approx([1e-3] * 5)
    assert lat["controller"] == pytest.approx([0.5e-3] * 5)
    assert lat["tick"] == pytest.approx([14e-3] + [10e-3] * 4)
    s = _stats(lat["e2e"])
    assert s["median"] == pytest.approx(4.0) and s["n"] == 5
    # a tick whose spikes never came is left out, not counted as zero
    del arr["spikes/thumb"][2]
    assert len(latencies(arr, 5, estimates=True)["e2e"]) == 4
    assert _stats([])["n"] == 0


def test_traced_lifts_keyed_as_latencies_wants_them():
    from dexgrip_ros.control.loopbench import TRACED, traced_lifts

    traces = {key: [{0: 0.0, 1: 0.01}, {0: 1.0}] for key in TRACED.values()}
    lifts = traced_lifts(traces, 2, estimates=True)
    assert len(lifts) == 2 and set(lifts[0]) == set(TRACED)
    assert lifts[1]["command"] == {0: 1.0}
    assert lifts[0]["taxels/thumb"] is traces["sim_node/taxels/thumb"][0]
    # without estimates the slip streams are not needed
    no_slip = {k: v for k, v in traces.items() if "/slip/" not in k}
    assert "slip/thumb" not in traced_lifts(no_slip, 2, estimates=False)[0]


def test_traced_lifts_refuse_a_missing_stream_or_a_missed_lift():
    from dexgrip_ros.control.loopbench import TRACED, traced_lifts
    from dexgrip_ros.errors import UserError

    traces = {key: [{0: 0.0}, {0: 1.0}] for key in TRACED.values()}
    del traces["afferent_node/spikes/finger"]
    with pytest.raises(UserError, match="no trace of afferent_node/spikes/finger"):
        traced_lifts(traces, 2, estimates=True)
    traces["afferent_node/spikes/finger"] = [{0: 0.0}]
    with pytest.raises(UserError, match="spikes/finger traced 1 lift"):
        traced_lifts(traces, 2, estimates=True)


def test_an_unknown_observer_is_refused():
    from dexgrip_ros.control.loopbench import bench_loop
    from dexgrip_ros.errors import UserError

    with pytest.raises(UserError, match="observer must be one of trace, client"):
        bench_loop(modes=(), observer="camera")
