"""The compiled skin kernel against its numpy reference, and the world's kernels.

``reference_step`` is the vectorised numpy implementation the simulator ran before
the kernel (:mod:`dexgrip_ros.sim.kernels`), operating on a :class:`TaxelSkin`'s
state and output arrays in place, so that two skins stepped by the two
implementations are compared value by value. It is not used by the package.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import replace

import numpy as np
import pytest

from dexgrip_ros.sim import kernels
from dexgrip_ros.sim.kernels import AT_LIMIT
from dexgrip_ros.sim.skin import SkinConfig, TaxelSkin


def reference_step(sk: TaxelSkin, delta, dU, mu_s, mu_d=None, delta_rate=None,
                   dt: float = 1e-3) -> None:
    """Advance ``sk`` by one step like :meth:`TaxelSkin.step`, with numpy."""
    cfg = sk.cfg
    D = sk.n_digits
    delta = np.asarray(delta, float)
    dU = np.asarray(dU, float)
    sk.delta[:] = delta
    sk.U += dU
    U = sk.U
    a2 = delta * cfg.radius_m
    np.maximum(a2, 0.0, out=a2)
    a2_max = max(a2.tolist())
    m = min(int(math.sqrt(a2_max) / sk.h) + 2, cfg.mdr_springs) if a2_max > 0 else 0
    m_prev = int(sk.ist[0])
    sk.ist[0] = m
    if m_prev > m:  # springs leaving the window: unload them
        sk.S[:, :, m:m_prev] = U.T[:, :, None]
        sk.sliding[:, m:m_prev] = False
        sk.slide_t[:, m:m_prev] = 0.0
        if m == 0:
            sk.flat_sliding[...] = False
    n_noise = sk.out.size
    start = sk.noise_start(n_noise)
    noise = sk.noise_table[start:start + n_noise].reshape(sk.out.shape) if start >= 0 else 0.0
    if m == 0:
        sk.sums[...] = 0.0
        sk.flags[...] = False
        sk.flat_b[...] = 0.0
        sk.out[...] = noise
        return
    same_mu = mu_d is None or mu_d is mu_s
    mu_s = np.asarray(mu_s, float).reshape(-1, 1)
    mu_d = mu_s if same_mu else np.asarray(mu_d, float).reshape(-1, 1)
    UT = U.T[:, :, None]
    fz = delta[:, None] - sk.gbar[:m]
    np.maximum(fz, 0.0, out=fz)
    h, R = sk.h, cfg.radius_m
    for k, x2 in enumerate(a2.tolist()):
        xc = math.sqrt(x2)
        j = int(xc / h)
        if j < m and x2 > 0.0:
            x0 = j * h
            fz[k, j] = (xc - x0) * (xc - x0) * (2.0 * xc + x0) / (3.0 * R * h)
    if delta_rate is None:
        fz *= sk.kz
    else:
        hc = np.asarray(delta_rate, float) * cfg.normal_damping_s_m
        hc += 1.0
        np.maximum(hc, 0.0, out=hc)
        hc *= sk.kz
        fz *= hc[:, None]
    in_c = fz > 0.0
    fn = fz.sum(axis=1) * 2.0
    S = sk.S[:, :, :m]
    if sk.ct > 0.0:
        ft = (U + dU * (sk.ct / (sk.kt * dt))).T[:, :, None] - S
    else:
        ft = UT - S
    ft *= sk.kt
    mag = np.hypot(ft[0], ft[1])
    mag += 1e-300
    sliding = sk.sliding[:, :m]
    if same_mu:
        ratio = mu_s * fz
        ratio /= mag
        shrink = np.minimum(ratio, 1.0)
        moved = ratio < 1.0
        slide = ratio <= AT_LIMIT
        slide &= in_c
        sk.slide_t[:, :m] = 0.0
    else:
        slide_t = sk.slide_t[:, :m]
        t_w = cfg.slip_weakening_s
        if t_w > 0.0:
            w = np.minimum(slide_t * (1.0 / t_w), 1.0)
            lim = mu_s + (mu_d - mu_s) * w
        else:
            lim = np.where(sliding, mu_d, mu_s)
        lim *= fz
        moved = mag > lim
        shrink = lim / mag
        shrink = np.where(moved, shrink, 1.0)
        slide = mag * AT_LIMIT >= lim
        slide &= in_c
        slide_t += dt
        slide_t *= moved & in_c
    ft *= shrink
    np.copyto(S, UT - ft * (1.0 / sk.kt), where=moved)
    sliding[...] = slide
    force_t = ft.sum(axis=2).T * -2.0
    a = np.sqrt(a2)
    shape = a2[:, None] - sk.ur2
    np.maximum(shape, 0.0, out=shape)
    np.sqrt(shape, out=shape)
    if a2_max < sk.a2_inside:
        vsum = shape @ sk.ucount
    else:
        k = bisect.bisect_left(sk.vr2.tolist(), a2_max)
        s = a2[:, None] - sk.vr2[:k]
        np.maximum(s, 0.0, out=s)
        vsum = np.sqrt(s, out=s) @ sk.vcount[:k]
    np.maximum(vsum, 1e-30, out=vsum)
    pressure = shape / vsum[:, None]
    normal = pressure * fn[:, None]
    contact = shape > 0.0
    ftr = ft.reshape(2 * D, m)
    T = ftr @ sk.abel_t[:m]
    tv = ftr @ sk.abel_vsum[:m]
    resid = force_t.T.ravel() - tv
    idx = np.minimum(sk.spring_of_u, m - 1)
    slipping = slide.take(idx, axis=1)
    slipping &= contact
    if sk.flat_coef > 0.0:
        tm = np.hypot(T[:D], T[D:])
        free = sk.flat_f * (a2 ** sk.flat_n)[:, None]
        trial = free - sk.flat_b
        if same_mu:
            left = mu_s * normal
        else:
            left = np.where(sk.flat_sliding, mu_d, mu_s) * normal
        left -= tm
        budget = np.maximum(left, 0.0)
        tf = np.minimum(np.maximum(trial, -budget), budget)
        sk.flat_b[...] = free - tf
        fslide = np.abs(trial) * AT_LIMIT > left
        fslide &= contact
        sk.flat_sliding[...] = fslide
        slipping |= fslide
    else:
        tf = np.zeros_like(normal)
    n_c, n_s = (np.concatenate([contact, slipping]) @ sk.ucount).reshape(2, D)
    T.reshape(2, D, -1)[...] += resid.reshape(2, D, 1) * pressure
    g = np.concatenate([normal, T, tf]).take(sk.inv, axis=1)
    out = g[:3 * D].reshape(3, D, -1)
    out[1:] -= g[None, 3 * D:] * sk.er[:, None, :]
    sk.out[...] = out + noise
    sk.force_n[:] = fn
    sk.force_t[...] = force_t
    sk.contact_radius[:] = a
    sk.sums[:, 4] = n_s / np.maximum(n_c, 1.0)
    sk.flags[1] = slipping.take(sk.inv, axis=1)
    sk.flags[0] = sk.tr2 < a2[:, None]


def _history(cfg: SkinConfig, n_digits: int, steps: int = 260):
    """A loading history that visits every branch: touch-down, press, tangential
    loading and reversal (stick, partial and gross slip), unloading out of contact
    (the window shrinking to nothing) and a second touch-down; a contact that grows
    past the real grid (the virtual grid's normalisation)."""
    d_max = cfg.indentation_for_force(6.0)
    for k in range(steps):
        ph = k / steps
        base = d_max * math.sin(math.pi * min(ph * 1.6, 1.0)) ** 2
        if 0.7 < ph < 0.78:
            base = -1.0 if k % 2 else -2e-5      # off the face, then just apart
        delta = np.array([base * (1.0 - 0.3 * j) for j in range(n_digits)])
        du = np.array([[4e-6 * math.cos(7 * ph + j), 2.5e-6 * math.sin(5 * ph - j)]
                       for j in range(n_digits)])
        rate = np.array([2e-3 * math.cos(9 * ph + j) for j in range(n_digits)])
        yield delta, du, rate


def _mu(n_digits: int, same: bool):
    mu_s = np.array([0.8, 0.45, 1.2][:n_digits])
    return mu_s, (None if same else np.array([0.6, 0.4, 1.0][:n_digits]))


CASES = {
    "default, mu_s > mu_d": (SkinConfig(), 2, False, True),
    "default, equal mu": (SkinConfig(), 2, True, True),
    "one digit, fine grid, no rate": (SkinConfig(rows=29, cols=29, pitch_m=0.5e-3), 1, False,
                                      False),
    "even grid, noiseless, tangential damping, instant weakening":
        (SkinConfig(rows=12, cols=16, noise_n=0.0, tangential_damping_s=2e-3,
                    slip_weakening_s=0.0), 2, False, True),
    "no flattening, 29 x 29 at 1 mm": (SkinConfig(rows=29, cols=29, flatten_ratio=0.0), 2,
                                       False, True),
}


@pytest.mark.parametrize("case", list(CASES))
def test_kernel_matches_numpy_reference(case):
    """Same inputs, same state, same outputs: every output and state array, every step."""
    cfg, n_digits, same, with_rate = CASES[case]
    a, b = TaxelSkin(cfg, n_digits, seed=5), TaxelSkin(cfg, n_digits, seed=5)
    mu_s, mu_d = _mu(n_digits, same)
    seen = set()
    scale = cfg.indentation_for_force(6.0) * cfg.E_star * cfg.pitch_m ** 2 / cfg.radius_m
    for delta, du, rate in _history(cfg, n_digits):
        r = rate if with_rate else None
        a.step(delta, du, mu_s, mu_d, r)
        reference_step(b, delta, du, mu_s, mu_d, r)
        for name in ("out", "sums", "U", "S", "slide_t", "flat_b"):
            x, y = getattr(a, name), getattr(b, name)
            assert np.allclose(x, y, rtol=1e-9, atol=1e-12 * max(scale, 1.0)), (name, delta)
        for name in ("flags", "sliding", "flat_sliding", "ist"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), (name, delta)
        seen.add((int(a.ist[0]) > 0, bool(a.flags[1].any()), bool(a.sliding.any())))
    # the history went through no contact, contact with and without slip
    assert {(False, False, False), (True, True, True), (True, False, False)} <= seen


def test_kernel_reference_comparison_catches_a_wrong_kernel():
    """The comparison above fails for a kernel input that differs a little (one step of
    a slightly different friction): it can tell implementations apart."""
    cfg = SkinConfig()
    a, b = TaxelSkin(cfg, 2, seed=5), TaxelSkin(cfg, 2, seed=5)
    mu_s, mu_d = _mu(2, False)
    diverged = False
    for k, (delta, du, rate) in enumerate(_history(cfg, 2, 120)):
        a.step(delta, du, mu_s * (1.001 if k == 40 else 1.0), mu_d, rate)
        reference_step(b, delta, du, mu_s, mu_d, rate)
        diverged |= not np.allclose(a.out, b.out, rtol=1e-9, atol=1e-12)
    assert diverged


def test_skin_outputs_are_updated_in_place():
    """The skin's named outputs are views of its packed arrays, the same every step."""
    sk = TaxelSkin(SkinConfig(), 2)
    views = (sk.normal, sk.shear_x, sk.contact, sk.force_n, sk.force_t)
    d = SkinConfig().indentation_for_force(2.0)
    sk.step(np.array([d, d]), np.zeros((2, 2)), np.array([0.5, 0.5]))
    assert all(v is w for v, w in zip(views, (sk.normal, sk.shear_x, sk.contact, sk.force_n,
                                               sk.force_t), strict=True))
    assert sk.force_n[1] == pytest.approx(2.0, rel=1e-9) and sk.contact[1].any()
    assert np.shares_memory(sk.normal, sk.out) and np.shares_memory(sk.force_t, sk.sums)


def test_quaternion_matrix_is_bullets():
    pb = pytest.importorskip("pybullet")
    rng = np.random.default_rng(1)
    m = np.empty(9)
    for q in rng.normal(size=(50, 4)):
        q = q / np.linalg.norm(q) * (1.0 + 1e-7 * rng.normal())   # nearly unit, as Bullet's
        kernels.quaternion_matrix(q, m)
        assert np.allclose(m, pb.getMatrixFromQuaternion(q.tolist()), rtol=0, atol=1e-15)


def test_slip_weakening_case_is_exercised():
    """The reference comparison covers the weakening law: springs slide for longer than
    a step in the mu_s > mu_d case (slide_t grows past dt)."""
    cfg = replace(SkinConfig(), noise_n=0.0)
    sk = TaxelSkin(cfg, 2, seed=0)
    mu_s, mu_d = _mu(2, False)
    longest = 0.0
    for delta, du, rate in _history(cfg, 2):
        sk.step(delta, du, mu_s, mu_d, rate)
        longest = max(longest, float(sk.slide_t.max()))
    assert longest > 5e-3


def test_step_results_are_fresh_and_consistent():
    """A StepResult keeps its values after later steps (its arrays are copies), and its
    named views read the packed arrays at the documented places."""
    from dexgrip_ros.core.command import GripCommand
    from dexgrip_ros.sim.world import GripperWorld

    with GripperWorld(seed=0) as w:
        w.reset()
        for _ in range(120):
            r = w.step(GripCommand(grip_force_n=2.0))
        kept = (r.taxel_forces.copy(), r.values.copy())
        r2 = w.step(GripCommand(grip_force_n=3.0, load_force_thumb_n=0.5))
    assert np.array_equal(r.taxel_forces, kept[0]) and np.array_equal(r.values, kept[1])
    assert not np.shares_memory(r.taxel_forces, r2.taxel_forces)
    for d in ("thumb", "finger"):
        fr = r.taxels[d]
        assert fr.normal_n.shape == (19, 19) and fr.contact.any()
        assert fr.normal_n.sum() == pytest.approx(r.contact_normal_n[d], rel=1e-6)
        assert fr.shear_x_n.sum() == pytest.approx(r.contact_tangential_n[d][0], abs=1e-6)
        assert r.contact_normal_n[d] == pytest.approx(2.0, rel=0.05)
        # the wrench of the object on the digit pushes the pad away from the face
        assert np.dot(r.wrench[d].force, r.pad_position[d] - r.object_position) > 0
    assert r.object_position[2] == pytest.approx(0.04, abs=1e-3)    # resting, centre 4 cm up


@pytest.mark.parametrize("cfg", [SkinConfig(), SkinConfig(rows=29, cols=29, pitch_m=0.5e-3),
                                 SkinConfig(rows=12, cols=16)])
def test_abel_weights_vanish_beyond_the_active_springs(cfg):
    """The kernel sums the Abel transform of the first m springs only over the taxel
    radii below x_m = (m + 1/2) h: exact because the weights beyond are exactly 0."""
    sk = TaxelSkin(cfg)
    assert np.all(np.diff(sk.ur2) > 0)            # distinct radii, ascending
    for m in range(1, cfg.mdr_springs + 1):
        outside = sk.ur >= (m + 0.5) * sk.h * (1 - 1e-12)
        assert not np.any(sk.abel_t[:m][:, outside])
        assert np.any(sk.abel_t[:m][:, ~outside]) or not np.any(~outside)
