"""The closed-loop soak's unseen drop (lift 38, seed 0), replayed in process.

Scored from the world's truth. Without the slide correction the block rolls out of the
grasp while the controller reports ``released`` (it now says why: the slide it sensed);
with it the block is held.
"""

from __future__ import annotations

import math
import os

import pytest

from dexgrip_ros.control.api import RELEASED, MemoryPrior
from dexgrip_ros.control.phase import PhaseController, PhaseParams
from dexgrip_ros.control.scoring import score
from dexgrip_ros.control.soakdrop import SOAK_DROP, replay_sequence, soak_drop_lift


def test_the_soak_drop_is_sensed_and_held():
    res = soak_drop_lift()
    s = score(res.trace)
    rep = res.report
    assert rep.outcome == RELEASED and rep.reason == ""
    assert s["lifted"] and not s["dropped"] and s["released"]
    m = rep.metrics
    assert m["slide_events"] >= 1                       # the roll was sensed ...
    assert m["slide_roll_deg"] < 2.0                    # ... and turned back
    assert rep.memory is not None


def test_without_the_slide_correction_it_drops_and_the_result_says_it_slid():
    res = soak_drop_lift(PhaseController(PhaseParams(slide_gain=0.0)))
    s = score(res.trace)
    rep = res.report
    assert s["lifted"] and s["dropped"] and not s["released"]     # the scorer: a drop
    assert rep.outcome == RELEASED                                 # the hand let go ...
    assert rep.reason.startswith("slid in the grasp")             # ... and says why
    assert rep.metrics["slide_roll_deg"] > 10.0
    assert rep.memory is None                # a rolled object's held weight is not stored


@pytest.mark.slow
@pytest.mark.skipif(os.environ.get("DEXGRIP_SOAK_REPLAY") != "1",
                    reason="39 lifts (~1.5 min): DEXGRIP_SOAK_REPLAY=1 runs it")
def test_the_soak_sequence_builds_the_recorded_prior_and_drops_without_the_correction():
    """Lifts 0-38 of the soak with one memory (about 40 lifts) by the controller as it
    was when the soak ran (no slide sensing): lift 38's object, seed and prior are
    SOAK_DROP's, and it drops."""
    off = PhaseParams(slide_gain=0.0, slide_shift_m=1.0, slide_report_m=1.0)
    out = replay_sequence(SOAK_DROP["soak_seed"], SOAK_DROP["lift"] + 1,
                          lambda: PhaseController(off))
    i, spec, lift_seed, prior, res = out[-1]
    assert spec.material.name == SOAK_DROP["object"]["material"]
    assert math.isclose(spec.mass, SOAK_DROP["object"]["mass_kg"])
    assert lift_seed == SOAK_DROP["lift_seed"]
    # The recorded prior was built by the slip model and hold rule of the soak's day; the
    # in-loop model and the hold's slip rule changed since (2026-12-22, docs/CONTROL.md
    # "The hold's slip rule"), which moves the slip corrections of the 38 earlier lifts and
    # so the remembered force ratios by < 1 % (5.415 against 5.457); the weights and the
    # density they give are the same to 1e-7. Lift 38 is the same situation: it drops.
    want = MemoryPrior(**SOAK_DROP["prior"])
    assert (prior.lift_count, prior.last_visual_id) == (want.lift_count, want.last_visual_id)
    assert prior.density_kg_m3 == pytest.approx(want.density_kg_m3, rel=1e-6)
    assert prior.last_weight_n == pytest.approx(want.last_weight_n, rel=1e-6)
    assert prior.force_ratio == pytest.approx(want.force_ratio, rel=0.01)
    assert prior.friction == pytest.approx(want.friction, rel=0.01)
    assert prior.last_force_ratio == pytest.approx(want.last_force_ratio, rel=0.01)
    assert score(res.trace)["dropped"] and res.report.outcome == RELEASED
    assert res.report.reason == ""                         # the drop the soak did not see
    assert not any(score(r.trace)["dropped"] for *_, r in out[:-1])
