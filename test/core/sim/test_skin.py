"""Contact mechanics of the taxel skin against closed-form laws."""

import math

import numpy as np
import pytest

from dexgrip_ros.sim.experiments import cattaneo_mindlin, run_press, run_slip_ramp
from dexgrip_ros.sim.skin import SkinConfig, TaxelSkin


def test_hertz_normal_force_and_taxel_sum():
    cfg = SkinConfig(noise_n=0.0)
    sk = TaxelSkin(cfg, n_digits=1)
    for n in (0.5, 2.0, 6.0):
        d = cfg.indentation_for_force(n)
        sk.step(np.array([d]), np.zeros((1, 2)), np.array([0.5]), np.array([0.5]))
        assert sk.force_n[0] == pytest.approx(n, rel=1e-9)          # MDR = Hertz, exactly
        assert sk.normal[0].sum() == pytest.approx(sk.force_n[0], rel=1e-9)
        a = math.sqrt(d * cfg.radius_m)
        assert sk.contact_radius[0] == pytest.approx(a)


@pytest.mark.parametrize("mu", [0.2, 0.5, 0.9])
def test_incipient_slip_follows_cattaneo_mindlin(mu):
    res = run_slip_ramp(mu, normal_n=2.0, steps=150)
    q = np.array([s["q_over_mu_p"] for s in res["steps"]])
    s = np.array([s["slip_fraction"] for s in res["steps"]])
    assert s[0] == 0.0 or q[0] < 0.02                 # starts from no slip
    assert res["monotonic"]
    assert res["first_slip_radius_ratio"] > 0.85      # the periphery slips first
    band = (q >= 0.1) & (q <= 0.9)
    assert band.sum() > 50
    assert np.max(np.abs(s[band] - cattaneo_mindlin(q[band]))) < 0.1
    # gross slip exactly at the Coulomb limit, then everything slides
    assert res["gross_slip_q_over_mu_p"] == pytest.approx(1.0, abs=0.01)
    assert s[-1] == 1.0


def test_brush_model_would_not_track_cattaneo_mindlin():
    """The coupling matters: independent springs under Hertz pressure slip far less."""
    rho = np.linspace(0, 1, 2001)[:-1]
    p = np.sqrt(1 - rho ** 2)
    # brush: each spring carries k*u until mu p; find u for Q/muP = 0.5
    area = 2 * np.pi * rho
    for u in np.linspace(0, 1, 20001):
        q = np.minimum(u, p)
        if (q * area).sum() / (p * area).sum() >= 0.5:
            break
    brush = (area * (u > p)).sum() / area.sum()
    assert brush < 0.2 < float(cattaneo_mindlin(0.5)) - 0.1


def test_press_friction_signature_far_above_noise():
    """The signature survives the noise of a real tactile sensor (0.2 mN per taxel)."""
    sensor = SkinConfig(noise_n=2e-4)
    pats = {(mu, sd): np.array(run_press(mu, increments=100, seed=sd,
                                         skin=sensor)["profile_shear_x_n"])
            for mu in (0.2, 0.5, 1.0) for sd in (0, 1)}
    noise = max(np.linalg.norm(pats[(mu, 0)] - pats[(mu, 1)]) for mu in (0.2, 0.5, 1.0))
    assert noise > 0                                   # the sensor noise is real
    for a, b in ((0.2, 0.5), (0.5, 1.0), (0.2, 1.0)):
        assert np.linalg.norm(pats[(a, 0)] - pats[(b, 0)]) > 5 * noise
    final = pats[(0.5, 0)][-1]
    # pressing alone: shear antisymmetric along the line (points pushed outwards,
    # friction on the skin inwards), net zero
    assert final[:9].sum() > 0 > final[10:].sum()
    assert abs(final.sum()) < 0.05 * np.abs(final).sum()


def test_skin_is_deterministic():
    a = run_press(0.5, increments=20, seed=3)
    b = run_press(0.5, increments=20, seed=3)
    c = run_press(0.5, increments=20, seed=4)
    assert a["shear_x_n"] == b["shear_x_n"]
    assert a["shear_x_n"] != c["shear_x_n"]


def test_equal_mu_shortcut_matches_general_path():
    cfg = SkinConfig(rows=15, cols=15)
    out = []
    for mu_d in (None, np.array([0.5])):
        sk = TaxelSkin(cfg, n_digits=1, seed=2)
        d = cfg.indentation_for_force(2.0)
        for k in range(1, 31):
            sk.step(np.array([d * k / 30]), np.zeros((1, 2)), np.array([0.5]), mu_d)
        for _ in range(120):
            sk.step(np.array([d]), np.array([[2e-6, 5e-7]]), np.array([0.5]), mu_d)
        out.append((sk.slipping.copy(), sk.shear_x.copy(), sk.force_t.copy()))
    assert np.array_equal(out[0][0], out[1][0])
    assert np.allclose(out[0][1], out[1][1]) and np.allclose(out[0][2], out[1][2])


def test_static_above_dynamic_friction():
    """mu_s > mu_d: springs break at mu_s and slide at mu_d; steady sliding at mu_d N."""
    from dexgrip_ros.sim.experiments import run_slip_ramp
    res = run_slip_ramp(0.8, mu_dynamic=0.6, steps=150, overshoot=2.0)
    assert 0.75 < res["gross_slip_q_over_mu_p"] < 1.0
    assert res["steps"][-1]["q_over_mu_p"] == pytest.approx(0.75, abs=0.01)


def test_slip_weakening_makes_breakaway_gradual():
    """Springs weaken from mu_s to mu_d over slip_weakening_s of sliding, not in one step.

    An instant drop makes every spring that breaks loose a force step (an impulse in
    the FA-II band); with weakening the tangential force changes by a fraction of that.
    """
    from dataclasses import replace

    from dexgrip_ros.sim.experiments import SLIP_RAMP_SKIN, run_slip_ramp

    def biggest_drop(d_c):
        res = run_slip_ramp(0.8, mu_dynamic=0.6, steps=300, overshoot=2.0,
                            skin=replace(SLIP_RAMP_SKIN, slip_weakening_s=d_c))
        q = np.array([r["tangential_n"] for r in res["steps"]])
        assert q[-1] / res["steps"][-1]["normal_n"] == pytest.approx(0.6, abs=0.01)
        return float(np.max(q[:-1] - q[1:]))

    instant, gradual = biggest_drop(0.0), biggest_drop(SkinConfig().slip_weakening_s)
    assert instant > 0.0
    assert gradual < 0.5 * instant
