"""The in-grasp slide detector (control/slide.py) on synthetic wrenches: no simulator.

A wrench is built from a contact point on the pad and the force there (torque = r x F
about the pad's centre), as the simulated fingertip sensor reports it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dexgrip_ros.control.slide import (
    PAD_RADIUS_M,
    SlideDetector,
    SlideParams,
    contact_height_m,
)
from dexgrip_ros.core.sensing import Wrench
from dexgrip_ros.errors import UserError

R = PAD_RADIUS_M
GRIP, LOAD = 9.0, 1.28


def wrench(digit: str, z: float = 0.0, x: float = 0.0, grip: float = GRIP,
           load: float = LOAD) -> Wrench:
    """The object's wrench on ``digit`` with the contact at height ``z`` (and ``x``
    along the face) on the pad: the thumb's contact faces +y, the finger's -y."""
    side = 1.0 if digit == "thumb" else -1.0
    r = np.array([x, side * math.sqrt(R * R - z * z - x * x), z])
    f = np.array([0.0, -side * grip, -load])      # pushed outward, pulled down
    return Wrench(f, np.cross(r, f))


def wrenches(zt: float, zf: float, **kw) -> dict:
    return {"thumb": wrench("thumb", zt, **kw), "finger": wrench("finger", zf, **kw)}


def test_contact_height_is_read_from_the_wrench_moment():
    for digit in ("thumb", "finger"):
        for z in (-2e-3, 0.0, 0.5e-3, 3e-3):
            w = wrench(digit, z)
            # off the apex (r_y < R for z != 0): solved on the sphere, exact
            assert contact_height_m(w.force, w.torque) == pytest.approx(z, abs=1e-12)
    w = wrench("thumb", 1e-3, grip=0.2)
    assert contact_height_m(w.force, w.torque) is None                 # no contact
    assert contact_height_m(np.array([0.0, -9.0, -1.0]), np.array([0.5, 0, 0])) is None
    assert contact_height_m(np.array([0.0, np.nan, -1.0]), np.zeros(3)) is None


def _run(det: SlideDetector, heights, **kw):
    out = []
    for zt, zf in heights:
        out.append(det.update(wrenches(zt, zf, **kw)))
        if not det.started:
            det.start()
    return out


def test_contacts_moving_apart_on_the_pads_is_a_slide_and_its_roll():
    det = SlideDetector()
    # the thumb's contact runs down its pad, the finger's up: the object rolls
    ramp = [(-k * 1.05e-4, k * 1.05e-4) for k in range(12)]
    out = _run(det, ramp)
    slides = [k for k, r in enumerate(out) if r.slide]
    # 0.3 mm of differential shift passed at k = 3, confirmed the next tick; then every
    # further 0.3 mm
    assert slides[0] == 4 and slides[1:] == [7, 10]
    r = out[-1]
    assert r.shift_m == pytest.approx((-11.55e-4, 11.55e-4), abs=1e-12)
    assert r.differential_m == pytest.approx(11.55e-4, abs=1e-12)
    assert r.roll_rad == pytest.approx(-11.55e-4 / R, rel=1e-9)
    assert det.events == 3
    assert det.max_differential_m == pytest.approx(11.55e-4, abs=1e-12)
    assert math.degrees(det.max_roll_rad) == pytest.approx(math.degrees(11.55e-4 / R),
                                                           rel=1e-9)


def test_contacts_moving_together_is_no_slide():
    """A taper or a symmetric press moves both contacts the same way: not a roll."""
    det = SlideDetector()
    out = _run(det, [(k * 2e-4, k * 2e-4) for k in range(12)])
    assert not any(r.slide for r in out) and det.events == 0
    assert out[-1].roll_rad == pytest.approx(0.0, abs=1e-6)


def test_a_contact_moving_along_the_face_is_no_slide():
    """The contact moving horizontally on the pad (the moment's other axes) is not
    the roll in the grip plane."""
    det = SlideDetector()
    out = []
    for k in range(12):
        w = {"thumb": wrench("thumb", 0.0, x=-k * 2e-4), "finger": wrench("finger", 0.0,
                                                                            x=k * 2e-4)}
        out.append(det.update(w))
        if not det.started:
            det.start()
    assert not any(r.slide for r in out)


def test_a_one_tick_jump_is_not_confirmed_and_no_reference_means_no_reading():
    det = SlideDetector()
    out = _run(det, [(0.0, 0.0), (0.0, 0.0), (-5e-4, 5e-4), (0.0, 0.0), (0.0, 0.0)])
    assert not any(r.slide for r in out)
    fresh = SlideDetector()
    r = fresh.update(wrenches(-2e-3, 2e-3))
    assert r.shift_m == (0.0, 0.0) and not r.slide and not fresh.started
    # no contact on a digit: no reference can be taken
    lost = SlideDetector()
    lost.update({"thumb": wrench("thumb", 0.0), "finger": None})
    assert not lost.start()


def test_load_share_drift_is_read_with_the_reference():
    det = SlideDetector()
    det.update(wrenches(0.0, 0.0))
    det.start()
    w = {"thumb": wrench("thumb", 0.0, load=1.0), "finger": wrench("finger", 0.0, load=1.56)}
    r = det.update(w)
    assert r.load_share == pytest.approx(1.0 / 2.56)
    assert r.load_share_change == pytest.approx(1.0 / 2.56 - 0.5)


def test_params_are_validated():
    with pytest.raises(UserError, match="shift_threshold_m"):
        SlideParams(shift_threshold_m=-1.0).validate()
    with pytest.raises(UserError, match="pad_radius_m"):
        SlideDetector(SlideParams(pad_radius_m=0.0))


def test_the_pad_radius_is_the_simulated_fingertips():
    """The detector's and the controller's pad radius are the hand's own (SkinConfig)."""
    from dexgrip_ros.control.phase import PhaseParams
    from dexgrip_ros.sim.skin import SkinConfig

    assert PAD_RADIUS_M == SkinConfig().radius_m == PhaseParams().pad_radius_m
