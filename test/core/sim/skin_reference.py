"""The skin's step in numpy: the reference the compiled kernel is tested against.

This is the vectorised implementation the simulator ran before the kernel
(:mod:`dexgrip_ros.sim.kernels`), operating on a :class:`TaxelSkin`'s state and
output arrays in place, so that two skins stepped by the two implementations can
be compared value by value (``test_skin_kernel.py``). Not used by the package.
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from dexgrip_ros.sim.kernels import AT_LIMIT
from dexgrip_ros.sim.skin import TaxelSkin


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
