"""controller_node: the Lift action end to end through the composed graph, goal rejection,
the stall fail-safe, determinism.

One composed graph (memory, sim lockstep, afferent, estimator when the graph has one,
controller) serves the module's lifts (dexgrip_ros/liftgraph.py); the baseline
fixed_high lifts the standard box (its schedule is fixed, so these tests do not move
when the phase controller is tuned).
"""

from __future__ import annotations

import math

import pytest

from dexgrip_ros.control.api import LiftGoal
from dexgrip_ros.control.baselines import truth_of
from dexgrip_ros.control.suite import object_from_dict
from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.liftgraph import GraphOptions, LiftGraph

WOOD = object_from_dict({"name": "wood_200g", "material": "wood", "mass_kg": 0.2}).spec
SHORT = LiftGoal(target_height_m=0.02, hold_duration_s=0.5)
TOLD = truth_of(WOOD)     # the baselines are told the weight (control/baselines.py)


@pytest.fixture(scope="module")
def graph():
    g = LiftGraph(GraphOptions(controller="fixed_high", stall_timeout_s=1.0))
    try:
        yield g
    finally:
        g.close()


def test_lift_action_end_to_end(graph):
    res = graph.lift(WOOD, "fixed_high", SHORT, seed=3, truth=TOLD)
    r = res.report
    assert r.outcome == "released", r.reason
    assert r.success and r.released and r.lifted
    assert r.metrics["controller"] == "fixed_high"
    # one GraspState and one GripCommand per tick, in tick order, the commands answering
    # tick k with tick k+1
    states = graph.col.by_tick["state"]
    cmds = graph.col.by_tick["command"]
    assert sorted(states) == list(range(res.ticks))
    assert sorted(cmds) == list(range(res.ticks))
    assert r.phases[:3] == ["preload", "load", "transitional"] and r.phases[-1] == "done"
    assert r.peak_grip_force_n == pytest.approx(30.0)
    # the scorer's view (truth): lifted, held, released, the 30 N grip far above GF_min
    if res.score:
        assert res.score["lifted"] and res.score["released"] and not res.score["dropped"]
        assert res.score["hold_safety_margin"] > 5.0
        assert res.score["mu_true"] == {d: 0.5 for d in DIGITS}


def test_same_seed_same_lift(graph):
    a = graph.lift(WOOD, "fixed_low", SHORT, seed=7, truth=TOLD)
    cmds_a = {k: (m.grip_force_n, m.load_force_thumb_n) for k, m in
              graph.col.by_tick["command"].items()}
    b = graph.lift(WOOD, "fixed_low", SHORT, seed=7, truth=TOLD)
    cmds_b = {k: (m.grip_force_n, m.load_force_thumb_n) for k, m in
              graph.col.by_tick["command"].items()}
    assert a.ticks == b.ticks and cmds_a == cmds_b
    assert a.score == b.score
    assert a.report.estimated_weight_n == b.report.estimated_weight_n


def _send(graph, goal_msg):
    send = graph.action.send_goal_async(goal_msg)
    assert graph.spinner.spin_until(send.done, 20.0)
    return send.result().get_result_async()


def _result(graph, fut, timeout=60.0):
    assert graph.spinner.spin_until(fut.done, timeout)
    return fut.result().result


@pytest.mark.parametrize("field,value,match", [
    ("target_height_m", math.nan, "target_height_m"),
    ("target_height_m", -0.01, "target_height_m"),
    ("destination", 0.5, "out of reach"),
])
def test_bad_goals_are_rejected_with_a_reason(graph, field, value, match):
    from dexgrip_interfaces.action import Lift

    goal = Lift.Goal(target_height_m=0.02, hold_duration_s=0.5)
    if field == "destination":
        goal.destination_m.x = value
    else:
        setattr(goal, field, value)
    res = _result(graph, _send(graph, goal))
    assert res.outcome == "rejected" and not res.success
    assert match in res.reason
    assert len(res.reason.splitlines()) == 1


def test_a_second_goal_while_one_runs_is_rejected(graph):
    from dexgrip_interfaces.action import Lift

    graph.set_controller("fixed_high", TOLD)
    percept = graph.reset(WOOD, 1)
    goal = Lift.Goal(target_height_m=0.02, hold_duration_s=0.5, percept=percept)
    first = _send(graph, goal)
    assert graph.spinner.spin_until(lambda: len(graph.col.by_tick.get("state", {})) > 5 or
                                    first.done(), 30.0)
    second = _result(graph, _send(graph, goal))
    assert second.outcome == "rejected" and "another goal" in second.reason
    assert _result(graph, first).outcome == "released"


def test_stalled_afferent_stream_keeps_the_grip_and_aborts(graph):
    """The afferent node stops publishing mid-hold: grip kept (> 0, arm stopped), abort."""
    afferent = graph.composed.node("afferent_node")
    real = dict(afferent.publishers_)

    class Muted:
        def publish(self, msg):   # the stream stops; the node lives on
            pass

    def on_tick(k):
        if k == 110:              # t = 1.1 s: the hold (scripted T_HOLD 0.95 .. T_REPLACE 1.55)
            for d in DIGITS:
                afferent.publishers_[d] = Muted()

    try:
        res = graph.lift(WOOD, "fixed_high", SHORT, seed=4, truth=TOLD, on_tick=on_tick)
    finally:
        afferent.publishers_.update(real)
    r = res.report
    assert r.outcome == "aborted" and not r.success
    assert "stalled" in r.reason and "afferent_node" in r.reason
    cmds = graph.col.by_tick["command"]
    last = cmds[max(cmds)]
    assert last.grip_force_n >= 0.8 * max(m.grip_force_n for m in cmds.values())
    assert last.arm_velocity_mps.z == 0.0
    # the object is still held (scorer: truth), not dropped
    if res.score:
        assert not res.score["dropped"]


def test_a_goal_without_its_graph_is_rejected(tmp_path):
    import rclpy
    from dexgrip_interfaces.action import Lift
    from rclpy.action import ActionClient
    from rclpy.context import Context
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from dexgrip_ros.controller_node import ControllerNode
    from dexgrip_ros.msgconv import percept_to_msg
    from dexgrip_ros.nodeutil import Spinner, make_executor

    ctx = Context()
    rclpy.init(context=ctx)
    ex = make_executor(ctx)
    # in a namespace of its own: the module's graph serves controller/lift in this domain
    # too, and a goal sent there would start a lift of that graph's (the next test's
    # goal was then refused: "another goal is running")
    ctl = ControllerNode(context=ctx, namespace="/alone", parameter_overrides=[
        Parameter("graph_timeout_s", value=0.5), Parameter("controller", value="fixed_low")])
    client = Node("alone_client", context=ctx, namespace="/alone")
    ex.add_node(ctl)
    ex.add_node(client)
    try:
        from dexgrip_ros.core.sensing import ObjectPercept

        p = percept_to_msg(ObjectPercept("box", "wood", (0.05, 0.04, 0.08), 0.0,
                                         (0.0, 0.0, 0.04)), 0.0)
        ac = ActionClient(client, Lift, "controller/lift")
        sp = Spinner(ex)
        assert sp.spin_until(ac.server_is_ready, 20.0)
        send = ac.send_goal_async(Lift.Goal(target_height_m=0.02, percept=p))
        assert sp.spin_until(send.done, 20.0)
        fut = send.result().get_result_async()
        assert sp.spin_until(fut.done, 20.0)
        res = fut.result().result
        assert res.outcome == "rejected"
        assert res.reason.startswith("graph not ready") and "sim_node" in res.reason
    finally:
        for n in (client, ctl):
            ex.remove_node(n)
            n.destroy_node()
        ex.shutdown()
        rclpy.try_shutdown(context=ctx)


def test_a_controller_that_raises_aborts_its_goal_and_the_node_serves_the_next(graph):
    """A bug in a controller's step (here: ZeroDivisionError in the hold) must not take
    controller_node down with the object in the hand: the goal aborts with the reason, the
    grip stays, the next goal is served."""
    node = graph.composed.node("controller_node")

    def broken(obs):
        raise ZeroDivisionError("float division by zero")

    def on_tick(k):
        if k == 110 and node._run is not None:      # the hold, as the stall test's
            node._run.controller.step = broken

    res = graph.lift(WOOD, "fixed_high", SHORT, seed=4, truth=TOLD, on_tick=on_tick)
    r = res.report
    assert r.outcome == "aborted" and not r.success
    assert "controller failed (ZeroDivisionError: float division by zero)" in r.reason
    cmds = graph.col.by_tick["command"]
    last = cmds[max(cmds)]
    assert last.grip_force_n >= 0.8 * max(m.grip_force_n for m in cmds.values())
    if res.score:
        assert not res.score["dropped"]
    again = graph.lift(WOOD, "fixed_high", SHORT, seed=5, truth=TOLD)
    assert again.report.outcome == "released", again.report.reason
