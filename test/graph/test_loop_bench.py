"""``dexgrip bench loop``: the real graph's loop timed from the nodes' own trace.

No timing is asserted: that every node of every mode traced every tick of the measured
lift (composed, and with one process per node: each process writes its trace as it is
stopped), and that the figures come from those stamps in causal order.
"""

from __future__ import annotations

import json
import os

from dexgrip_ros.tracing import ENV

STATS = {"median", "p99", "max", "n"}


def test_bench_loop_traced_in_both_modes(capfd, monkeypatch):
    # capfd: the EventsExecutor enables faulthandler, which needs a real stderr
    from dexgrip_ros.cli import main

    monkeypatch.delenv(ENV, raising=False)
    assert main(["bench", "loop", "--json"]) == 0
    res = json.loads(capfd.readouterr().out)
    assert res["observer"] == "trace" and res["lifts"] == 1
    for mode in ("composed", "processes"):
        r = res[mode]
        assert r["outcomes"] == ["released"], r["outcomes"]
        ticks = r["ticks"]
        assert ticks > 200
        # every tick but the last (no command answers it) is timed, end to end and per hop
        assert set(r["latency_ms"]) == STATS and r["latency_ms"]["n"] == ticks - 1
        assert set(r["hops_ms"]) == {"afferent", "estimator", "controller"}
        for hop in r["hops_ms"].values():
            assert hop["n"] == ticks - 1
        # causal: a command is sent after the taxels of the tick it answers
        assert r["latency_ms"]["median"] > 0 and r["hops_ms"]["afferent"]["median"] > 0
        assert 0 < r["real_time_factor"] and r["tick_ms"]["n"] == ticks - 1
    assert res["latency_ms"] == res["processes"]["latency_ms"]
    assert res["real_time_factor"] == res["composed"]["real_time_factor"]
    assert ENV not in os.environ          # the bench's own setting did not leak
