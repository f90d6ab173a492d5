"""Faults in the in-process loop (closedloop.run_lift) and the study runner's memory.

A recording controller (no phase logic) presses for a few ticks; what it observes
must carry each fault exactly as faults.py defines it. One world and no friction
network, so each loop costs well under a second after the sim's warm-up.
"""

from __future__ import annotations

import numpy as np
import pytest

from dexgrip_ros.control.api import RELEASED, LiftReport, TickOutput
from dexgrip_ros.core.command import GripCommand
from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.core.materials import Material
from dexgrip_ros.core.objects import ObjectSpec
from dexgrip_ros.faults import FaultSpec, StaleMemory, TaxelFaults

TICKS = 14


class Recorder:
    """Presses at 3 N for TICKS ticks and keeps every observation and the percept."""

    name = "recorder"

    def __init__(self) -> None:
        self.obs, self.percept, self._done = [], None, False

    def start(self, goal, percept, prior):
        self.percept, self.prior = percept, prior
        return GripCommand(grip_force_n=3.0)

    def step(self, obs):
        self.obs.append(obs)
        self._done = len(self.obs) >= TICKS
        return TickOutput(command=GripCommand(grip_force_n=3.0), phase="preload")

    @property
    def done(self):
        return self._done

    def abort(self, reason):
        self._done = True
        return GripCommand(grip_force_n=3.0)

    def report(self):
        return LiftReport(outcome=RELEASED)


SPEC = ObjectSpec(material=Material.uniform(0.6, "wood", 600.0), mass_kg=0.2,
                  visual_id="wood-box")


def lift(faults=None):
    from dexgrip_ros.control.closedloop import run_lift

    rec = Recorder()
    run_lift(rec, SPEC, seed=3, friction=False, faults=faults)
    return rec


@pytest.fixture(scope="module")
def plain():
    return lift()


def test_dead_taxels_reach_the_controller_repaired_from_their_neighbours(plain):
    # the sensor's dead taxels read 0 (sim_node's fault); the readers repair them
    # (core.sensing.repair_dead_taxels): the controller sees the neighbour fill, never 0
    from dexgrip_ros.core.sensing import repair_dead_taxels

    f = FaultSpec(dead_taxels=0.3, dead_taxel_seed=5)
    rec = lift(f)
    masks = TaxelFaults(0.3, 5)
    for d in DIGITS:
        last = rec.obs[-1].digits[d].taxels
        m = masks.mask(d, last.rows, last.cols)
        assert m.sum() > 0
        for o in rec.obs:
            t = o.digits[d].taxels
            assert np.all(t.normal_n[:, m] != 0), "a dead taxel reaches the controller as 0"
            # the dead ones are the fill of their live neighbours
            want = repair_dead_taxels(masks.apply(t))
            assert np.array_equal(t.normal_n, want.normal_n)
            assert np.array_equal(t.shear_x_n, want.shear_x_n)
        ref = plain.obs[-1].digits[d].taxels
        assert np.array_equal(last.normal_n[:, ~m], ref.normal_n[:, ~m])


def test_silence_latency_and_percept_reach_the_controller(plain):
    rec = lift(FaultSpec(silence=("FA_I",), spike_latency_ticks=2, percept_material="suede"))
    assert plain.percept.material == "wood" and rec.percept.material == "suede"
    fa1 = 0
    for d in DIGITS:
        cls = plain.obs[0].digits[d].units.unit_class
        for k, o in enumerate(rec.obs):
            got = o.digits[d].spikes
            if k < 2:
                assert len(got) == 0
                continue
            want = plain.obs[k - 2].digits[d].spikes
            keep = cls[want.unit_index] != 0
            fa1 += int(np.sum(~keep))
            assert np.array_equal(got.unit_index, want.unit_index[keep])
            assert got.t0 == plain.obs[k].digits[d].spikes.t0   # restamped to tick k
    assert fa1 > 0, "FA-I fired in the intact press"


def test_doubled_noise_changes_the_spikes_only(plain):
    rec = lift(FaultSpec(afferent_noise_scale=2.0))
    for d in DIGITS:
        assert np.array_equal(rec.obs[-1].digits[d].taxels.normal_n,
                              plain.obs[-1].digits[d].taxels.normal_n), "the sensor is intact"
    assert any(not np.array_equal(a.digits[d].spikes.unit_index, b.digits[d].spikes.unit_index)
               for a, b in zip(rec.obs, plain.obs, strict=True) for d in DIGITS)


def test_study_memory_is_the_stale_record_then_learns(tmp_path):
    from types import SimpleNamespace

    from dexgrip_ros.control.faultstudy import prior_from_store, remember
    from dexgrip_ros.core.materials import load_materials
    from dexgrip_ros.memory import MemoryStore

    wood = load_materials()["wood"]
    f = FaultSpec(stale_memory=StaleMemory(0.5, 0.5, 5))
    with MemoryStore(tmp_path / "m.sqlite3") as store:
        f.seed_memory(store)
        p = prior_from_store(store, SimpleNamespace(material="wood"))
        assert p.force_ratio == pytest.approx(0.5 / wood.mu_static)
        assert p.density_kg_m3 == pytest.approx(0.5 * wood.density_kg_m3) and p.lift_count == 5
        assert prior_from_store(store, SimpleNamespace(material="unknown")).force_ratio is None
        remember(store, LiftReport(outcome=RELEASED, memory={
            "material": "wood", "density_kg_m3": wood.density_kg_m3,
            "force_ratio": 1 / wood.mu_static, "friction": wood.mu_static},
            last_object={"visual_id": "w", "material": "wood", "force_ratio_thumb": 1.0,
                         "force_ratio_finger": 1.0, "weight_n": 2.0}))
        q = prior_from_store(store, SimpleNamespace(material="wood"))
        assert q.lift_count == 6 and p.force_ratio < q.force_ratio < 1 / wood.mu_static
        assert q.last_visual_id == "w" and q.last_weight_n == 2.0


def test_the_in_process_study_runs_a_row_per_condition_and_object():
    from pathlib import Path

    from dexgrip_ros.control.faultstudy import run_in_process, summarise_conditions
    from dexgrip_ros.faults import FaultSpec, StaleMemory

    tiny = Path(__file__).resolve().parents[3] / "config" / "suites" / "tiny.yaml"
    conds = [FaultSpec(), FaultSpec(name="stale", stale_memory=StaleMemory(0.5, 0.5, 2),
                                    dead_taxels=0.2, phase=(("k_mec", 0.8),))]
    rows = run_in_process(conds, tiny, limit=1, goal_kw={"hold_duration_s": 0.3})
    assert [(r["condition"], r["object"]) for r in rows] == [
        ("baseline", "wood_suede_faces"), ("stale", "wood_suede_faces")]
    s = summarise_conditions(rows)
    assert list(s) == ["baseline", "stale"] and all(v["lifts"] == 1 for v in s.values())
