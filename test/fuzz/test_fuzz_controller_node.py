"""controller_node against hostile streams and goals: alive, bounded, and right afterwards.

controller_node only reads its streams while a lift runs, so the test plays the
rest of the graph itself: three nodes named ``sim_node``, ``afferent_node`` and
``estimator_node`` (with the endpoints the controller's readiness probe checks)
answer every GripCommand of tick k with a fixed valid tick k (both digits' taxels,
spikes, wrench, slip and friction estimates; contact from 0.1 s to the schedule's
end, no contact after it). Clean, that sequence gives a complete ``fixed_high``
lift (outcome ``released``).

The hostile part: N messages on each of the eleven subscribed topics (the five
streams of each digit and ``vision/percept``) published while lifts run, and N
Lift goals (mutants of a valid goal: NaN, negative and huge heights and hold times,
destinations out of reach, hostile percept strings), one a round, most refused at once.
Afterwards: the node is alive, its RSS grew < 20 MB, and a valid goal over the
valid tick sequence gives exactly the clean run's commands and result.
"""

from __future__ import annotations

import math
import os
import time

import numpy as np
import pytest
from dexgrip_interfaces.action import Lift
from dexgrip_interfaces.msg import (
    AfferentSpikes,
    FrictionEstimate,
    GripCommand,
    ObjectPercept,
    SlipEstimate,
    TaxelArray,
)
from geometry_msgs.msg import WrenchStamped
from rclpy.action import ActionClient
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosfuzz import Fuzzer, rss_mb
from std_msgs.msg import Header

from dexgrip_ros import controller_node, topics
from dexgrip_ros.afferents.model import AfferentPopulation
from dexgrip_ros.control.baselines import FIXED_HIGH_N
from dexgrip_ros.control.scripted import T_END
from dexgrip_ros.controller_node import ControllerNode
from dexgrip_ros.core.estimates import FrictionEstimate as FrictionCore
from dexgrip_ros.core.estimates import SlipEstimate as SlipCore
from dexgrip_ros.core.sensing import ObjectPercept as PerceptCore
from dexgrip_ros.core.sensing import TaxelBlock, UnitTable, Wrench
from dexgrip_ros.msgconv import (
    friction_to_msg,
    lift_result_from_msg,
    percept_to_msg,
    slip_to_msg,
    spikes_to_msg,
    taxels_to_msg,
    wrench_to_msg,
)
from dexgrip_ros.nodeutil import EndpointReporter

ROWS, COLS, N, DT = 3, 4, 10, 1e-3
TICK_S = N * DT
TICKS = int(round(T_END / TICK_S)) + 20          # the schedule, then the digits open
DIGITS = topics.DIGITS
PERCEPT = PerceptCore("box", "wood", (0.05, 0.04, 0.08), 0.0, (0.0, 0.0, 0.04))
STREAMS = ("taxels", "spikes", "wrench", "slip", "friction")


def valid_ticks() -> list[dict[tuple[str, str], object]]:
    """Per tick, per (digit, stream): the message the graph would send."""
    out = []
    pops = {d: AfferentPopulation(ROWS, COLS, pitch_m=1e-3, dt=DT, seed=j)
            for j, d in enumerate(DIGITS)}
    units = {d: UnitTable.from_units(p.units) for d, p in pops.items()}
    for k in range(TICKS):
        t = (k * N + np.arange(N)) * DT
        press = ((t >= 0.1) & (t < T_END)).astype(np.float32)[:, None, None] * 0.2
        fz = np.broadcast_to(press, (N, ROWS, COLS)).astype(np.float32)
        fx = (0.1 * fz).astype(np.float32)
        tick = {}
        for d in DIGITS:
            block = TaxelBlock(d, k, k * TICK_S, 1e-3, DT, fz, fx, np.zeros_like(fz))
            spikes = pops[d].process(fz, fx, block.shear_y_n, t0=block.stamp)
            load = 0.98 if 0.7 <= k * TICK_S < 2.0 else 0.0       # half of 200 g carried
            tick[(d, "taxels")] = taxels_to_msg(block)
            tick[(d, "spikes")] = spikes_to_msg(d, units[d], spikes)
            tick[(d, "wrench")] = wrench_to_msg(Wrench(np.array([0.0, 0.0, -load]),
                                                       np.zeros(3)), block.stamp)
            tick[(d, "slip")] = slip_to_msg(SlipCore(d, k, block.stamp + 9 * DT, 0.0,
                                                     ROWS * COLS if press[-1] else 0, False))
            tick[(d, "friction")] = friction_to_msg(FrictionCore(d, k, block.stamp, 0.5))
        out.append(tick)
    return out


TYPES = {"taxels": (TaxelArray, topics.taxels), "spikes": (AfferentSpikes, topics.spikes),
         "wrench": (WrenchStamped, topics.wrench),
         "slip": (SlipEstimate, topics.slip_estimate),
         "friction": (FrictionEstimate, topics.friction_estimate)}


class FakeGraph:
    """sim_node, afferent_node and estimator_node as the controller sees them: endpoints
    for its readiness probe, and tick k's messages in answer to the command of tick k."""

    def __init__(self, ros, ticks) -> None:
        self.ticks = ticks
        q = topics.STREAM_QOS
        self.nodes = {n: ros.add(Node(n, context=ros.context))
                      for n in ("sim_node", "afferent_node", "estimator_node")}
        sim, aff, est = self.nodes.values()
        owner = {"taxels": sim, "wrench": sim, "spikes": aff, "slip": est, "friction": est}
        self.pub = {(d, s): owner[s].create_publisher(TYPES[s][0], TYPES[s][1](d), q)
                    for d in DIGITS for s in STREAMS}
        self.percept = sim.create_publisher(ObjectPercept, topics.PERCEPT, topics.LATCHED_QOS)
        sim.create_publisher(Header, topics.SCENE_RESET, topics.LATCHED_QOS)
        aff.create_subscription(Header, topics.SCENE_RESET, lambda _m: None, topics.LATCHED_QOS)
        for d in DIGITS:
            for node in (aff, est):
                node.create_subscription(TaxelArray, topics.taxels(d), lambda _m: None, q,
                                         raw=True)
            est.create_subscription(AfferentSpikes, topics.spikes(d), lambda _m: None, q,
                                    raw=True)
        self.commands: dict[int, tuple] = {}
        sim.create_subscription(GripCommand, topics.GRIP_COMMAND, self._on_command,
                                topics.COMMAND_QOS)
        for node in self.nodes.values():
            EndpointReporter(node)
        self.answer = True

    def _on_command(self, msg) -> None:
        k = int(msg.tick)
        v = msg.arm_velocity_mps
        self.commands[k] = (msg.grip_force_n, msg.load_force_thumb_n, msg.load_force_finger_n,
                            v.x, v.y, v.z)
        if self.answer and 0 <= k < len(self.ticks):
            for key, m in self.ticks[k].items():
                self.pub[key].publish(m)


def valid_goal() -> Lift.Goal:
    return Lift.Goal(target_height_m=0.02, hold_duration_s=0.5,
                     percept=percept_to_msg(PERCEPT, 0.0))


class Client:
    def __init__(self, ros) -> None:
        self.ros = ros
        self.node = ros.add(Node("fuzz_lift_client", context=ros.context))
        self.action = ActionClient(self.node, Lift, topics.LIFT_ACTION)

    def send(self, goal):
        """The goal's result future (None if the server did not take it)."""
        send = self.action.send_goal_async(goal)
        assert self.ros.spin_until(send.done, 20.0), "controller_node did not answer a goal"
        handle = send.result()
        return handle.get_result_async() if handle.accepted else None

    def lift(self, fake: FakeGraph, timeout: float = 60.0):
        fake.commands.clear()
        fut = self.send(valid_goal())
        assert fut is not None and self.ros.spin_until(fut.done, timeout)
        rep = lift_result_from_msg(fut.result().result)
        return rep, dict(fake.commands)


def comparable(rep) -> tuple:
    m = {k: v for k, v in rep.metrics.items() if k != "wall_s"}
    return (rep.outcome, rep.reason, rep.released, rep.lifted, rep.duration_s,
            rep.peak_grip_force_n, rep.estimated_weight_n, tuple(rep.phases), sorted(m.items()))


def goals_for(n: int) -> int:
    """Hostile goals of a run of n messages per topic: n up to 150, then n / 10 (the
    issue's 1000 requests per service at make fuzz's 10 000)."""
    return n if n <= 150 else max(150, n // 10)


#: make fuzz's full run takes minutes: its bound grows with N (pyproject's 300 s default)
FUZZ_TIMEOUT_S = max(300.0, 0.4 * int(os.environ.get("DEXGRIP_FUZZ_N", "150")))


def drain(ros, quiet_s: float = 0.5, limit_s: float = 60.0) -> None:
    """Spin until no callback ran for ``quiet_s``: every queued hostile message is taken."""
    end = time.monotonic() + limit_s
    while time.monotonic() < end:
        t0 = time.monotonic()
        ros.executor.spin_once(timeout_sec=quiet_s)
        if time.monotonic() - t0 >= quiet_s:
            return


@pytest.mark.timeout(FUZZ_TIMEOUT_S)
def test_hostile_streams_and_goals_leave_the_controller_alive_bounded_and_right(
        ros, fuzz_n, monkeypatch):
    # a lift whose tick 0 a hostile message spoilt waits for tick 0's bound: short here
    monkeypatch.setattr(controller_node, "FIRST_TICK_S", 0.3)
    node = ros.add(ControllerNode(context=ros.context, parameter_overrides=[
        Parameter("controller", value="fixed_high"), Parameter("baseline.mass_kg", value=0.2),
        Parameter("memory_timeout_s", value=0.0), Parameter("stall_timeout_s", value=0.3),
        Parameter("graph_timeout_s", value=20.0)]))
    fake = FakeGraph(ros, valid_ticks())
    client = Client(ros)
    assert ros.spin_until(client.action.server_is_ready, 20.0)

    clean, clean_cmds = client.lift(fake)
    assert clean.outcome == "released", clean.reason
    assert clean.peak_grip_force_n == FIXED_HIGH_N and len(clean_cmds) > 250

    fuzzer = Fuzzer(seed=21, max_len=20_000)
    bases = dict(fake.ticks[120])                              # a tick of the hold
    bases[("-", "percept")] = percept_to_msg(PERCEPT, 0.0)
    pubs = dict(fake.pub) | {("-", "percept"): fake.percept}
    for _ in range(topics.STREAM_QOS.depth):                  # DDS buffers at their largest
        for key, base in bases.items():
            pubs[key].publish(fuzzer.largest(base))
        ros.spin_until(lambda: False, 0.0)
    ros.spin_until(lambda: False, 0.5)
    rss0 = rss_mb()
    streams = {key: fuzzer.stream(base, fuzz_n) for key, base in bases.items()}
    # A goal every round, as a client sends them: each answered before the next, its
    # result asked for at once (the action's services keep 10 requests: a client that
    # floods them loses requests, not the server). Most are rejected at once, a valid one
    # starts a lift that the hostile streams then meet, the goals meanwhile are refused.
    results = []
    t_loop = time.monotonic()
    n_goals = goals_for(fuzz_n)
    goals = fuzzer.stream(valid_goal(), n_goals, random_share=0.2)
    every = fuzz_n // n_goals
    for i in range(fuzz_n):
        if i % every == 0 and len(results) < n_goals:
            send = client.action.send_goal_async(next(goals))
            assert ros.spin_until(send.done, 20.0), f"goal {i} not answered"
            assert send.result().accepted              # refusals are results, with a reason
            results.append(send.result().get_result_async())
            ros.spin_until(results[-1].done, 0.5)      # a refusal; else a lift runs on
        for key, stream in streams.items():
            pubs[key].publish(next(stream))
        ros.spin_until(lambda: False, 0.0)
        if i % 20 == 0:
            ros.spin_until(lambda: False, 0.02)
    assert ros.spin_until(lambda: all(f.done() for f in results), 120.0), \
        f"{sum(not f.done() for f in results)} goals never ended"
    outcomes = [f.result().result.outcome for f in results]
    t_loop = time.monotonic() - t_loop
    lifts = sum(o != "rejected" for o in outcomes)
    assert ros.spin_until(lambda: node._run is None, 30.0)
    drain(ros)
    grown = rss_mb() - rss0
    print(f"controller_node fuzz: {fuzz_n} messages on each of {len(streams)} topics, "
          f"{len(results)} goals ({lifts} lifts started), {node.dropped} stream messages "
          f"dropped, RSS grew {grown:.2f} MB; the stream took {t_loop:.0f} s")
    assert len(results) == n_goals                       # every goal answered
    assert lifts > 0                                   # hostile streams did meet running lifts
    assert grown < 20.0, f"RSS grew {grown:.1f} MB"
    after, after_cmds = client.lift(fake)                      # right afterwards
    assert comparable(after) == comparable(clean), (after.outcome, after.reason)
    assert after_cmds == clean_cmds
    assert not math.isnan(after.duration_s)


def test_a_flooding_peer_cannot_grow_a_running_lift(ros, fuzz_n):
    """Messages of ticks not waited for, and spikes of the other digit, are dropped."""
    node = ros.add(ControllerNode(context=ros.context, parameter_overrides=[
        Parameter("controller", value="fixed_high"), Parameter("baseline.mass_kg", value=0.2),
        Parameter("memory_timeout_s", value=0.0), Parameter("stall_timeout_s", value=600.0)]))
    ticks = valid_ticks()
    fake = FakeGraph(ros, ticks[:5])                  # the graph stops answering at tick 5
    client = Client(ros)
    assert ros.spin_until(client.action.server_is_ready, 20.0)
    fut = client.send(valid_goal())
    assert ros.spin_until(lambda: node._run is not None and node._run.tick == 5, 30.0)
    run = node._run
    rng = np.random.default_rng(3)
    n = max(fuzz_n, 200)
    for _ in range(n):
        k = int(rng.choice([0, 3, 4, 6, 7, 1000, 2**40, int(rng.integers(2**63))]))
        for d in DIGITS:
            for s in ("taxels", "slip", "friction"):
                m = ticks[6][(d, s)]
                m.tick = k
                fake.pub[(d, s)].publish(m)
        other = ticks[6][("finger", "spikes")]            # the finger's spikes on the thumb
        fake.pub[("thumb", "spikes")].publish(other)
        ros.spin_until(lambda: False, 0.0)
    ros.spin_until(lambda: False, 1.0)
    stored = sum(len(store[d]) for store in (run.taxels, run.slip, run.friction, run.spikes)
                 for d in DIGITS)
    assert stored <= 4 * 2 * 3, stored              # ticks 4, 5 (and 6) at most
    assert run.counts["spikes/thumb"] == 5          # no foreign spike counted
    assert node.dropped > 0        # (DDS's depth-100 queues may drop some of the flood first)
    assert run.tick == 5 and not fut.done()          # the lift waits on, unharmed
    fake.answer = False
