"""estimator_node and controller_node stopped or killed during a closed-loop lift's hold.

The lift graph as one process per node (dexgrip_ros/liftgraph.py: memory, sim in
lockstep, afferent, estimator, controller), driven through the Lift action by this
test's client, which also scores (ground truth). Specified outcomes:

- estimator_node SIGSTOPped or SIGKILLed in the hold: controller_node's stall bound
  (``stall_timeout_s``, wall time; 5 s here) runs out on the estimates of the tick it waits for;
  it sends its controller's safe grip (never less than the hold's grip: the hand never
  opens on the held object; the arm stops) as the next tick, and the goal aborts with
  one line naming the stalled streams (``streams stalled: no message of tick k ...
  estimator_node (estimation/thumb/slip) ...``). In lockstep sim_node runs that one tick and
  then waits: the object is still held, off the table, when the goal has ended.
- controller_node SIGKILLed in the hold: sim_node (lockstep) runs no further tick: the
  last command it ran stays applied and the world stays where it is (the object held,
  off the table, no tick published after the last commanded one); it logs that it
  waits for the next tick's command. A restarted controller_node serves the next goal
  from a scene reset (``released``).

The controllers of these tests are the ``fixed_high`` baseline (its schedule is fixed,
so the hold's ticks do not move when the phase controller is tuned) and, slow, ``phase``.
"""

from __future__ import annotations

import signal
import time

import pytest

from dexgrip_ros import topics
from dexgrip_ros.control.api import LiftGoal
from dexgrip_ros.control.baselines import truth_of
from dexgrip_ros.control.suite import object_from_dict
from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.liftgraph import GraphOptions, LiftGraph

WOOD = object_from_dict({"name": "wood_200g", "material": "wood", "mass_kg": 0.2}).spec
GOAL = LiftGoal(target_height_m=0.02, hold_duration_s=0.5)
HOLD_TICK = 115            # t = 1.15 s: fixed_high's hold (0.95 .. 1.55 s), the object up
#                            (the phase controller's hold comes later: its 10th tick)
STALL_S = 5.0          # the stall bound: a loaded machine's tick stays well below it


@pytest.fixture
def lift_graph(tmp_path, short_lease):
    g = LiftGraph(GraphOptions(processes=True, controller="fixed_high",
                               stall_timeout_s=STALL_S, log_dir=tmp_path))
    try:
        yield g
    finally:
        g.close()


def child(graph: LiftGraph, name: str):
    return next(c for c in graph.procs.children if c.name == name)


def in_hold(graph: LiftGraph, k: int) -> bool:
    """Whether tick k is the tenth tick of the controller's hold phase (its GraspStates)."""
    states = graph.col.by_tick.get("state", {})
    return k >= HOLD_TICK and sum(m.phase == "hold" for m in states.values()) >= 10


def held_at_end(graph: LiftGraph) -> tuple[float, bool]:
    """(object height above its start in mm, table contact) at the last tick sim_node ran."""
    objs = graph.col.by_tick["object_truth"]
    z0, last = objs[min(objs)].pose.position.z, objs[max(objs)]
    return (last.pose.position.z - z0) * 1e3, bool(last.table_contact)


def assert_grip_kept(graph: LiftGraph, fault_tick: int) -> None:
    cmds = graph.col.by_tick["command"]
    hold = max(cmds[k].grip_force_n for k in range(fault_tick - 10, fault_tick))
    after = [cmds[k] for k in sorted(cmds) if k >= fault_tick]
    assert after, "no command after the fault"
    assert min(c.grip_force_n for c in after) >= 0.8 * hold, \
        [round(c.grip_force_n, 2) for c in after]     # never opens on the held object
    assert after[-1].arm_velocity_mps.z == 0.0                 # the arm stopped


@pytest.mark.parametrize("sig, controller", [
    (signal.SIGSTOP, "fixed_high"),
    pytest.param(signal.SIGKILL, "fixed_high", marks=pytest.mark.slow),
    pytest.param(signal.SIGSTOP, "phase", marks=pytest.mark.slow),
], ids=["SIGSTOP-fixed_high", "SIGKILL-fixed_high", "SIGSTOP-phase"])
def test_a_stalled_estimator_keeps_the_grip_and_aborts_naming_the_stall(lift_graph, sig,
                                                                       controller):
    g = lift_graph
    est = child(g, "estimator_node")
    fault = {}

    def on_tick(k: int) -> None:
        if not fault and in_hold(g, k):
            fault["tick"] = k
            if sig == signal.SIGKILL:          # the graph's liveness check is not the test's
                g.procs.children.remove(est)
            est.proc.send_signal(sig)

    try:
        res = g.lift(WOOD, controller, GOAL, seed=2,
                     truth=truth_of(WOOD) if controller != "phase" else None, on_tick=on_tick)
    finally:
        if sig == signal.SIGSTOP:
            est.proc.send_signal(signal.SIGCONT)
        else:
            est.proc.wait(10)
    r = res.report
    assert fault, f"the lift ended before tick {HOLD_TICK}: {r.outcome} ({r.reason})"
    assert r.outcome == "aborted" and not r.success
    assert r.reason.startswith("streams stalled: no message of tick ") and "\n" not in r.reason
    named = "; ".join(f"estimator_node ({topics.slip_estimate(d)})" for d in DIGITS)
    assert r.reason.endswith(f"within {STALL_S:g} s from {named}"), r.reason   # nobody else
    assert_grip_kept(g, fault["tick"])
    rise_mm, on_table = held_at_end(g)
    assert rise_mm > 5.0 and not on_table, (rise_mm, on_table)      # still held, up
    if res.score:
        assert not res.score["dropped"]


@pytest.mark.slow
def test_a_killed_controller_leaves_the_lockstep_world_holding_and_a_restart_serves(
        lift_graph):
    g = lift_graph
    ctl = child(g, "controller_node")
    fault = {}

    def on_tick(k: int) -> None:
        if not fault and in_hold(g, k):
            fault["tick"] = k
            ctl.proc.send_signal(signal.SIGKILL)

    from dexgrip_ros.errors import UserError

    with pytest.raises(UserError, match=r"controller_node \(exit code -9\)"):
        g.lift(WOOD, "fixed_high", GOAL, seed=2, truth=truth_of(WOOD), on_tick=on_tick)
    g.procs.children.remove(ctl)
    objs = g.col.by_tick["object_truth"]
    g.spinner.spin_until(lambda: False, 1.0)          # what was on its way has arrived
    last = max(objs)
    cmds = g.col.by_tick["command"]
    # the last command sent may have died with its sender's DDS writer: sim_node ran the
    # last one it got (the one that came in after tick k's state or the one before)
    assert max(cmds) - 1 <= last <= max(cmds) and last >= fault["tick"], (last, max(cmds))
    wait_s = 3.0                                      # past sim_node's lockstep_warn_s (2 s)
    g.spinner.spin_until(lambda: False, wait_s)
    assert max(objs) == last                          # and no tick after it
    rise_mm, on_table = held_at_end(g)
    assert rise_mm > 5.0 and not on_table, (rise_mm, on_table)
    sim_log = (g.opts.log_dir / "sim_node.log").read_text()
    assert f"s for a GripCommand with tick {last + 1}" in sim_log, sim_log[-2000:]
    # a new controller_node serves from the next scene reset
    spec = next(s for s in g._specs() if s.name == "controller_node")
    g.procs.start(spec)
    t0 = time.monotonic()
    g.wait_ready()
    res = g.lift(WOOD, "fixed_high", GOAL, seed=2, truth=truth_of(WOOD))
    assert res.report.outcome == "released", (res.report.reason, time.monotonic() - t0)
    assert all(len(g.col.by_tick[f"truth/{d}"]) == res.ticks for d in DIGITS)
