"""The preload profile: approach, the 6 N ramp, the friction window seen from the taxels."""

import numpy as np
import pytest

from dexgrip_ros.control.preload import (
    APPROACH,
    DONE,
    FAILED,
    Preload,
    PreloadParams,
    PreloadWindow,
    contact_force,
    ramp_grip,
)
from dexgrip_ros.core.command import GripCommand
from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.core.sensing import TaxelBlock
from dexgrip_ros.errors import UserError

N = 10


def _block(d, k, force):
    z = np.zeros((N, 3, 3), np.float32)
    fz = z.copy()
    fz[:, 1, 1] = force
    return TaxelBlock(d, k, k * N * 1e-3, 1e-3, 1e-3, fz, z, z)


def test_the_ramp_starts_when_both_digits_touch_and_the_window_agrees():
    p = PreloadParams()
    pre, win = Preload(p), PreloadWindow(p)
    assert pre.first_command() == p.approach_n
    # the thumb touches at tick 3, the finger at tick 5: the press starts after tick 5
    grips, ends = [], []
    for k in range(30):
        blocks = {"thumb": _block("thumb", k, 0.2 if k >= 3 else 0.0),
                  "finger": _block("finger", k, 0.2 if k >= 5 else 0.0)}
        if not pre.finished:
            grips.append(pre.update(k, blocks))
        if win.observe(k, blocks):
            ends.append(k)
    assert pre.contact_tick == win.contact_tick == 5
    assert pre.window == win.window == (6, 5 + p.window_ticks)
    assert ends == [5 + p.window_ticks]                  # reported once, at the window's end
    # grips[k] is the command of tick k + 1
    assert grips[:5] == [p.approach_n] * 5               # ticks 1..5: closing
    ramp = grips[5:5 + p.ramp_ticks]                     # ticks 6..15: the ramp
    assert ramp[0] == pytest.approx(ramp_grip(1, p)) and np.all(np.diff(ramp) > 0)
    assert ramp[-1] == pytest.approx(p.peak_n)
    assert grips[5 + p.ramp_ticks:] == [p.peak_n] * (p.window_ticks - p.ramp_ticks + 1)
    assert pre.state == DONE and len(grips) == 6 + p.window_ticks


def test_no_contact_fails_after_the_timeout():
    p = PreloadParams(timeout_s=0.05)
    pre = Preload(p)
    blocks = {d: _block(d, 0, 0.0) for d in DIGITS}
    for k in range(10):
        pre.update(k, blocks)
        if pre.finished:
            break
    assert pre.state == FAILED and k + 1 == p.timeout_ticks
    assert Preload(p).state == APPROACH


@pytest.mark.parametrize("change, match", [
    ({"approach_n": 7.0}, "approach_n < peak_n"),
    ({"peak_n": float("nan")}, "finite"),
    ({"ramp_s": 0.001}, "at least one tick"),
    ({"contact_n": 0.0}, "contact_n"),
])
def test_bad_parameters_are_refused(change, match):
    with pytest.raises(UserError, match=match):
        PreloadParams(**change).validate()


def test_in_the_world_the_ramp_presses_both_pads_to_the_peak():
    from dexgrip_ros.core.objects import ObjectSpec
    from dexgrip_ros.sim.world import GripperWorld

    p = PreloadParams()
    pre = Preload(p)
    with GripperWorld(seed=0) as world:
        world.reset(ObjectSpec())
        grip, k = pre.first_command(), 0
        while not pre.finished:
            out = None
            for _ in range(N):
                out = world.step(GripCommand(grip_force_n=grip))
            cfg = world.skin_cfg
            f = out.taxel_forces
            blocks = {d: TaxelBlock(d, k, out.t, cfg.pitch_m, world.dt,
                                    f[0, j].reshape(1, cfg.rows, cfg.cols),
                                    f[1, j].reshape(1, cfg.rows, cfg.cols),
                                    f[2, j].reshape(1, cfg.rows, cfg.cols))
                      for j, d in enumerate(DIGITS)}
            grip = pre.update(k, blocks)
            k += 1
        assert pre.state == DONE
        assert 2 <= pre.contact_tick <= 25          # the pads close 4 mm at about 5 cm/s
        pressed = [contact_force(b) for b in blocks.values()]
        assert pressed == pytest.approx([p.peak_n] * 2, rel=0.1)
