"""``dexgrip bench floor``: the relay graph runs its lockstep chain tick by tick.

No timing is asserted: only the JSON's structure and that every tick's messages went
round the chain (sim -> afferent -> estimator -> controller -> sim).
"""

from __future__ import annotations

import json
import time

import pytest

from dexgrip_ros.control import floorbench
from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.errors import UserError
from dexgrip_ros.liftgraph import _Collector

STATS = {"median", "p99", "max", "n"}


def _check_mode(r: dict, ticks: int, warmup: int, observer: str = "trace") -> None:
    total = ticks + warmup
    chain = r["chain"]
    assert r["observer"] == observer
    assert chain["every_command_answers_its_tick"], chain
    assert chain["ticks"] == total
    # traced: the relays' own stamps of the chain's streams (no ground truth is built:
    # nobody reads it); the client's: every stream it takes
    streams = {"command", "state"} | {f"{s}/{d}" for d in DIGITS
                                      for s in ("taxels", "spikes", "slip")}
    if observer == "client":
        streams |= {"object_truth"} | {f"truth/{d}" for d in DIGITS}
    assert set(chain["messages"]) == streams
    assert all(n == total for n in chain["messages"].values()), chain["messages"]
    # every measured tick but the last (its command is never sent) has its latency
    assert set(r["latency_ms"]) == STATS and r["latency_ms"]["n"] == ticks - 1
    assert set(r["hops_ms"]) == {"afferent", "estimator", "controller"}
    assert all(set(h) == STATS and h["n"] == ticks - 1 for h in r["hops_ms"].values())
    assert r["tick_ms"]["n"] == ticks - 1 and r["real_time_factor"] > 0
    assert r["ticks"] == ticks and r["warmup"] == warmup


def test_bench_floor_json_every_command_answers_its_tick(capfd):
    # capfd: the EventsExecutor enables faulthandler, which needs a real stderr
    from dexgrip_ros.cli import main

    assert main(["bench", "floor", "--ticks", "6", "--warmup", "2", "--json"]) == 0
    res = json.loads(capfd.readouterr().out)
    assert res["ticks"] == 6 and res["warmup"] == 2 and res["burn_ms"] == {}
    # the real lift's message sizes (docs/BENCHMARKS.md)
    assert res["message_bytes"]["taxels"] == 43412 and res["message_bytes"]["spikes"] == 7240
    assert "composed" not in res
    _check_mode(res["processes"], 6, 2)
    assert set(res["processes"]["cpu_ms_per_tick"]) == set(floorbench.RELAYS) | {"lift_client"}
    assert res["latency_ms"] == res["processes"]["latency_ms"]
    assert len(res["load_average"]) == len(res["load_average_after"]) == 3


def test_composed_floor_with_burnt_cpu_runs_the_same_chain():
    res = floorbench.bench_floor(modes=("composed",), ticks=4, warmup=1,
                                 burn_ms={"afferent_node": 0.2, "controller_node": 0.1},
                                 observer="client")
    assert res["burn_ms"] == {"afferent_node": 0.2, "controller_node": 0.1}
    _check_mode(res["composed"], 4, 1, observer="client")
    assert set(res["composed"]["cpu_ms_per_tick"]) == {"graph (composed)"}


def test_chain_is_false_when_a_tick_is_missing():
    col = _Collector()
    total = 3
    for k in range(total):
        stamp = time.perf_counter()
        for name in ["command", "state", "object_truth"] + [f"{s}/{d}" for d in DIGITS
                                                            for s in ("slip", "truth")]:
            col.put(name, k, object(), stamp)
        for d in DIGITS:
            col.arrived(f"taxels/{d}", stamp)
            col.arrived(f"spikes/{d}", stamp)
    assert floorbench.chain(col, total)["every_command_answers_its_tick"]
    del col.by_tick["command"][1]                # a command that never came
    assert not floorbench.chain(col, total)["every_command_answers_its_tick"]
    col.put("command", 1, object(), None)
    del col.by_tick["slip/thumb"][2]             # an estimate of another tick
    col.put("slip/thumb", 5, object(), None)
    assert not floorbench.chain(col, total)["every_command_answers_its_tick"]


def test_traced_chain_is_false_when_a_tick_is_missing():
    col = _Collector()
    total = 3
    for k in range(total):
        col.put("state", k, object(), None)
    stamps = {name: {k: 0.01 * k for k in range(total)} for name in
              ["command"] + [f"{s}/{d}" for d in DIGITS for s in ("taxels", "spikes", "slip")]}
    ok = floorbench.chain_traced(stamps, col, total)
    assert ok["every_command_answers_its_tick"] and ok["messages"]["spikes/finger"] == total
    del stamps["spikes/finger"][1]               # a relay that did not publish tick 1
    assert not floorbench.chain_traced(stamps, col, total)["every_command_answers_its_tick"]
    stamps["spikes/finger"][1] = 0.01
    del col.by_tick["state"][2]                  # the last state never reached the client
    assert not floorbench.chain_traced(stamps, col, total)["every_command_answers_its_tick"]


def test_burn_spends_cpu_time_and_bad_burns_are_one_line_errors(capfd):
    from dexgrip_ros.cli import main

    t0 = time.thread_time()
    floorbench.burn(0.02)
    assert time.thread_time() - t0 >= 0.02
    assert floorbench.parse_burn("sim_node=2.5, afferent_node=0") == {"sim_node": 2.5,
                                                                     "afferent_node": 0.0}
    for bad in ("memory_node=1", "sim_node", "sim_node=-1", "sim_node=nan", "sim_node=x"):
        with pytest.raises(UserError):
            floorbench.parse_burn(bad)
    assert main(["bench", "floor", "--burn", "sim_node=-1"]) != 0
    err = capfd.readouterr().err
    assert "--burn sim_node" in err and err.count("\n") == 1 and "Traceback" not in err


def test_split_floor_runs_three_relays_in_one_process():
    res = floorbench.bench_floor(modes=("split",), ticks=4, warmup=1,
                                 burn_ms={"estimator_node": 0.1}, samples=2)
    _check_mode(res["split"], 4, 1)
    assert res["split"]["processes"] == [["sim_node"], ["afferent_node", "estimator_node",
                                                        "controller_node"]]
    assert set(res["split"]["cpu_ms_per_tick"]) == {
        "sim_node", "afferent_node+estimator_node+controller_node", "lift_client"}
    assert res["message_bytes"]["taxels"] < 43412 / 4           # 2 samples, not 10


@pytest.mark.parametrize("argv", [["floorbench"], ["floorbench", "--relay", "memory_node"],
                                  ["floorbench", "--relay", "sim_node", "--burn"],
                                  ["floorbench", "--relay", "sim_node", "--bogus", "1"],
                                  ["floorbench", "--relay", "sim_node", "--samples", "x"]])
def test_a_relay_process_with_bad_arguments_is_a_one_line_error(capfd, argv):
    assert floorbench.main(argv) == 2
    err = capfd.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1, err
