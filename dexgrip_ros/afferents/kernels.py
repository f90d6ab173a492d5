"""Compiled kernels of the afferent population model (numba, single-threaded).

One :func:`run_block` call runs a block of samples through the whole model;
per sample: load the frame, clip the normal force, differences over the
derivative window (ring buffer of the last ``k`` frames), intensities and
rates of every unit (FA-I/SA-I per taxel, SA-II field sums, the FA-II
band-pass), then integrate-and-fire with reset by subtraction. The
random numbers (spike thresholds, the optional intensity noise) are drawn
inside the kernel from numpy ``Generator`` objects passed in (numba advances
their state in place), one per class, in (sample, unit) order, so the spikes
depend only on the seed and the input — not on how the stream is cut into
blocks — and a class's random numbers do not depend on the other classes'
spikes (two runs that differ in one class's parameters share the others'
noise, and the changed class sees the same threshold sequence).

All state lives in arrays owned by :class:`~dexgrip_ros.afferents.model.AfferentPopulation`
and is updated in place; the caller checks the input (:func:`check_block`)
before, so :func:`run_block` cannot fail half-way. The inner loops are written
so that LLVM vectorises them (1-D views, indices that are provably >= 0, sums
over explicit lanes); there is no fast-math, so the order of every sum is fixed
by the code. ``cache=True`` keeps the compiled code on disk (``__pycache__``),
so only the first call after an install or a change pays the compile time
(about 10 s; loading the cache takes about 1 s).
"""

from __future__ import annotations

import numba
import numpy as np

#: Threshold distributions (``kind`` per class).
GAUSSIAN, EXPONENTIAL, GAMMA = 0, 1, 2
#: Class codes as in :mod:`dexgrip_ros.afferents.params`.
_FA_I, _SA_I, _FA_II, _SA_II = 0, 1, 2, 3
_MIN_THR = np.float32(0.05)


def compiled_entry(dispatcher, args):
    """The compiled code ``dispatcher`` runs for ``args``, callable without dispatch; or None.

    A numba dispatcher types every argument on every call to choose its compiled
    version; :func:`run_block`'s tuple of four ``Generator`` objects has no fast typing
    path, which costs ≈ 40 µs a call (a third of a 10-sample block of a 19 x 19 pad).
    Called once the dispatcher has run ``args`` (so their version exists), this returns
    that version's entry point, which unboxes its arguments by their compiled types
    and so may only be called with arguments of exactly the same numba types (the
    caller keeps them so); None when numba does not expose it.
    """
    try:
        sig = tuple(dispatcher.typeof_pyval(a) for a in args)
        return dispatcher.overloads[sig].entry_point
    except (AttributeError, KeyError, TypeError):
        return None


@numba.njit(cache=True, inline="always")
def draw_threshold(rng, kind, cv, shape):
    """One spike threshold (mean 1) of distribution ``kind``.

    Gaussian ``1 + cv·N(0,1)`` clipped at 0.05, exponential, or gamma with
    shape ``shape`` (= 1/cv²) divided by the shape.
    """
    if kind == GAUSSIAN:
        return max(np.float32(1.0 + cv * rng.standard_normal()), _MIN_THR)
    if kind == EXPONENTIAL:
        return np.float32(rng.standard_exponential())
    return np.float32(rng.standard_gamma(shape) / shape)


@numba.njit(cache=True)
def draw_thresholds(rngs, cls, kind, cv, shape, out):
    """``out[u]`` = a new threshold for unit ``u`` of class ``cls[u]``, in unit order."""
    for u in range(out.size):
        c = cls[u]
        out[u] = draw_threshold(rngs[c], kind[c], cv[c], shape[c])


_LANES = 16  # explicit partial sums: vectorisable, fixed summation order


@numba.njit(cache=True)
def check_block(Z, Y, X):
    """(smallest normal force, whether every value is finite) of frames [T, n_taxels]."""
    zmin = np.full(_LANES, np.inf, dtype=np.float32)
    acc = np.zeros(_LANES, dtype=np.float32)  # stays 0 unless a value is NaN or inf
    n = Z.shape[1]
    nb = n // _LANES * _LANES
    for t in range(Z.shape[0]):
        zt = Z[t]
        yt = Y[t]
        xt = X[t]
        for b in range(0, nb, _LANES):
            for m in range(_LANES):
                z = zt[b + m]
                zmin[m] = z if z < zmin[m] else zmin[m]
                acc[m] += (z - z) + (yt[b + m] - yt[b + m]) + (xt[b + m] - xt[b + m])
        for i in range(nb, n):
            z = zt[i]
            zmin[0] = z if z < zmin[0] else zmin[0]
            acc[0] += (z - z) + (yt[i] - yt[i]) + (xt[i] - xt[i])
    finite = True
    for m in range(_LANES):
        finite = finite and acc[m] == 0.0
    return float(zmin.min()), finite


@numba.njit(cache=True)
def field_sums(ptr, idx, frame, out):
    """SA-II field sums: ``out[:, j]`` = the rows of ``frame`` [3, n_taxels] summed.

    The field of unit ``j`` is the taxels ``idx[ptr[j]:ptr[j+1]]``.
    """
    fz = frame[0]
    fy = frame[1]
    fx = frame[2]
    for j in range(out.shape[1]):
        sz = np.float32(0.0)
        sy = np.float32(0.0)
        sx = np.float32(0.0)
        for p in range(ptr[j], ptr[j + 1]):
            i = idx[p]
            sz += fz[i]
            sy += fy[i]
            sx += fx[i]
        out[0, j] = sz
        out[1, j] = sy
        out[2, j] = sx


@numba.njit(cache=True, inline="always")
def _rate(cf, z, dz, ay, dy, ax, dx):
    """Integrator increment (rate·dt) for the six features.

    ``cf`` = (six coefficients, offset, cap) of the class.
    """
    r = (cf[0] * z + cf[1] * dz + cf[2] * ay + cf[3] * dy + cf[4] * ax + cf[5] * dx) - cf[6]
    if r < 0:
        r = np.float32(0.0)
    if r > cf[7]:
        r = cf[7]
    return r


@numba.njit(cache=True, inline="always")
def _class_row(coef, offset, cap, c):
    return (coef[c, 0], coef[c, 1], coef[c, 2], coef[c, 3], coef[c, 4], coef[c, 5],
            offset[c], cap[c])


@numba.njit(cache=True)
def _taxel_rates(zt, yt, xt, zr, yr, xr, sc, cf_a, cf_b, ra, rb):
    """One frame through the 1-taxel fields: ``ra``/``rb`` = increments of FA-I/SA-I.

    ``zr, yr, xr``: the frame ``k`` samples ago (the derivative window), replaced
    by this one (normal force clipped at 0); ``sc`` scales the differences when
    the window spans a gap.
    """
    for i in range(zt.size):
        z = max(zt[i], np.float32(0.0))
        y = yt[i]
        x = xt[i]
        dz = abs(z - zr[i]) * sc
        dy = abs(y - yr[i]) * sc
        dx = abs(x - xr[i]) * sc
        zr[i] = z
        yr[i] = y
        xr[i] = x
        ay = abs(y)
        ax = abs(x)
        ra[i] = _rate(cf_a, z, dz, ay, dy, ax, dx)
        rb[i] = _rate(cf_b, z, dz, ay, dy, ax, dx)


@numba.njit(cache=True)
def _contact_totals(zr, yr, xr, gate, out):
    """``out`` = summed Z, Y, X of the taxels with Z > gate (all if gate <= 0)."""
    az = np.zeros(_LANES)
    ay = np.zeros(_LANES)
    ax = np.zeros(_LANES)
    every = gate <= 0
    n = zr.size
    nb = n // _LANES * _LANES
    for b in range(0, nb, _LANES):
        for m in range(_LANES):
            z = zr[b + m]
            on = every or z > gate
            az[m] += z if on else 0.0
            ay[m] += yr[b + m] if on else 0.0
            ax[m] += xr[b + m] if on else 0.0
    for i in range(nb, n):
        z = zr[i]
        if every or z > gate:
            az[0] += z
            ay[0] += yr[i]
            ax[0] += xr[i]
    out[0] = az.sum()
    out[1] = ay.sum()
    out[2] = ax.sum()


@numba.njit(cache=True)
def run_block(Z, Y, X, gap, dt, k, lay, sa2_ptr, sa2_idx, sos, zi_unit, gate, vector,
              coef, offset, cap, cls_p, ucls, use_noise,
              ring, ring2, ring_gap, zi, fstate, istate, v, thr, refr_left, rngs):
    """Run frames ``Z, Y, X`` [T, n_taxels] through the population, in place.

    Frames are float32, normal = Z, shear_y = Y, shear_x = X.
    lay = (n_taxels, FA-I per taxel, SA-I per taxel, SA-II units, FA-II units);
    units are ordered FA-I (taxel-major), SA-I, SA-II, FA-II; ``sa2_ptr``,
    ``sa2_idx``: the SA-II fields (:func:`field_sums`). ``gap``: seconds
    missing before the first frame. ``cls_p`` = per class code: threshold
    distribution, its CV and gamma shape, intensity-noise amplitude, refractory
    steps; ``ucls`` the class code of every unit. State: ``ring`` [k, 3, n_taxels]
    / ``ring2`` [k, 3, n_sa2] the last k frames / SA-II field sums (slot
    ``istate[0]`` is the oldest), ``ring_gap`` [k] the accumulated gap time when
    each slot was written, ``zi`` [sections, 2, 3]
    the FA-II filter state, ``fstate`` = (accumulated gap, its value at the
    previous frame, the previous band-passed Z, Y, X), ``istate`` = (ring slot,
    started), ``v``/``thr``/``refr_left`` per unit; ``rngs`` one generator per
    class code (thresholds and intensity noise). Returns the spikes
    (unit, bin), sorted by bin, then unit.
    """
    kind, cv, shape, noise_amp, refr_steps = cls_p
    n_tax, fa_per, sa_per, n2, nf = lay
    T = Z.shape[0]
    n1 = n_tax * fa_per
    q0 = n1 + n_tax * sa_per
    f0 = q0 + n2
    n_units = f0 + nf
    # class segments of the unit table, in unit order
    seg_code = (_FA_I, _SA_I, _SA_II, _FA_II)
    seg_start = (0, n1, q0, f0)
    seg_stop = (n1, q0, f0, n_units)
    cf_fa1 = _class_row(coef, offset, cap, _FA_I)
    cf_sa1 = _class_row(coef, offset, cap, _SA_I)
    cf_sa2 = _class_row(coef, offset, cap, _SA_II)
    cf_fa2 = _class_row(coef, offset, cap, _FA_II)
    n_sec = sos.shape[0]
    kdt = k * dt
    cap_out = n_units + 1024
    out_u = np.empty(cap_out, dtype=np.int32)
    out_b = np.empty(cap_out, dtype=np.int32)
    n_out = 0
    drive = np.empty(n_units, dtype=np.float32)  # rate·dt of every unit, this sample
    ra = np.empty(n_tax, dtype=np.float32)
    rb = np.empty(n_tax, dtype=np.float32)
    sums = np.empty((3, n2), dtype=np.float32)
    tot = np.empty(3)
    bp = np.empty(3)
    for t in range(T):
        if n_out + n_units > cap_out:  # room for every unit firing in this bin
            cap_out = 2 * cap_out + n_units
            nu = np.empty(cap_out, dtype=np.int32)
            nb = np.empty(cap_out, dtype=np.int32)
            nu[:n_out] = out_u[:n_out]
            nb[:n_out] = out_b[:n_out]
            out_u, out_b = nu, nb
        if t == 0:
            fstate[0] += gap
        g_now = fstate[0]
        slot = istate[0]
        first = istate[1] == 0
        if first:  # history = the first frame: derivatives start at 0
            for s in range(k):
                ring_gap[s] = g_now
                for i in range(n_tax):
                    ring[s, 0, i] = max(Z[t, i], np.float32(0.0))
                    ring[s, 1, i] = Y[t, i]
                    ring[s, 2, i] = X[t, i]
        # derivative over the window, scaled when the window spans a gap
        dg = g_now - ring_gap[slot]
        sc = np.float32(1.0) if dg == 0.0 else np.float32(kdt / (kdt + dg))
        ring_gap[slot] = g_now
        frame = ring[slot]
        # --- FA-I and SA-I (1-taxel fields): straight into the drive with one unit
        # per taxel, else through ra/rb to every unit of the taxel
        da = drive[:n1] if fa_per == 1 else ra
        db = drive[n1:q0] if sa_per == 1 else rb
        _taxel_rates(Z[t], Y[t], X[t], frame[0], frame[1], frame[2], sc, cf_fa1, cf_sa1,
                     da, db)
        if fa_per != 1:
            for i in range(n1):
                drive[i] = ra[i // fa_per]
        if sa_per != 1:
            for i in range(q0 - n1):
                drive[n1 + i] = rb[i // sa_per]
        # --- SA-II: sums over the fields of the (clipped) frame just stored
        if n2 > 0:
            field_sums(sa2_ptr, sa2_idx, frame, sums)
        for j in range(n2):
            sz = sums[0, j]
            sy = sums[1, j]
            sx = sums[2, j]
            if first:
                for s in range(k):
                    ring2[s, 0, j] = sz
                    ring2[s, 1, j] = sy
                    ring2[s, 2, j] = sx
            dz = abs(sz - ring2[slot, 0, j]) * sc
            dy = abs(sy - ring2[slot, 1, j]) * sc
            dx = abs(sx - ring2[slot, 2, j]) * sc
            ring2[slot, 0, j] = sz
            ring2[slot, 1, j] = sy
            ring2[slot, 2, j] = sx
            drive[q0 + j] = _rate(cf_sa2, sz, dz, abs(sy), dy, abs(sx), dx)
        # --- FA-II: band-pass (cascaded biquads, as scipy.signal.sosfilt) of the
        # summed forces of the taxels in contact
        if nf > 0:
            _contact_totals(frame[0], frame[1], frame[2], gate, tot)
            if first:  # steady state for the first totals
                for s in range(n_sec):
                    for c in range(3):
                        zi[s, 0, c] = zi_unit[s, 0] * tot[c]
                        zi[s, 1, c] = zi_unit[s, 1] * tot[c]
                fstate[1] = g_now
                fstate[2] = 0.0
                fstate[3] = 0.0
                fstate[4] = 0.0
            for c in range(3):
                w = tot[c]
                for s in range(n_sec):
                    yv = sos[s, 0] * w + zi[s, 0, c]
                    zi[s, 0, c] = sos[s, 1] * w - sos[s, 4] * yv + zi[s, 1, c]
                    zi[s, 1, c] = sos[s, 2] * w - sos[s, 5] * yv
                    w = yv
                bp[c] = w
            dgf = g_now - fstate[1]
            scf = 1.0 if dgf == 0.0 else dt / (dt + dgf)
            fz = abs(bp[0])
            dfz = abs(bp[0] - fstate[2]) * scf
            fy = abs(bp[1])
            dfy = abs(bp[1] - fstate[3]) * scf
            fx = abs(bp[2])
            dfx = abs(bp[2] - fstate[4]) * scf
            fstate[1] = g_now
            fstate[2] = bp[0]
            fstate[3] = bp[1]
            fstate[4] = bp[2]
            if vector:  # magnitude of the weighted band-passed components
                f = np.sqrt((cf_fa2[0] * fz) ** 2 + (cf_fa2[1] * dfz) ** 2
                            + (cf_fa2[2] * fy) ** 2 + (cf_fa2[3] * dfy) ** 2
                            + (cf_fa2[4] * fx) ** 2 + (cf_fa2[5] * dfx) ** 2)
            else:
                f = (cf_fa2[0] * fz + cf_fa2[1] * dfz + cf_fa2[2] * fy + cf_fa2[3] * dfy
                     + cf_fa2[4] * fx + cf_fa2[5] * dfx)
            r = np.float32(min(max(f - cf_fa2[6], 0.0), cf_fa2[7]))
            for j in range(nf):
                drive[f0 + j] = r
        # --- Israelsson's additive intensity noise (optional), rectified again
        if use_noise:
            for g in range(4):
                c = seg_code[g]
                namp = noise_amp[c]
                if namp > 0:
                    rng = rngs[c]
                    for u in range(seg_start[g], seg_stop[g]):
                        drive[u] = max(drive[u] + np.float32(namp * rng.standard_normal()),
                                       np.float32(0.0))
        # --- integrate-and-fire, in unit order (spikes sorted by unit within the bin)
        for u in range(n_units):
            rl = refr_left[u]  # refractory: no integration, count down
            vu = v[u] + (drive[u] if rl <= 0 else np.float32(0.0))
            refr_left[u] = rl - 1 if rl > 0 else rl
            if vu >= thr[u]:
                # reset by subtraction; at most one spike per bin, the excess carries over
                c = ucls[u]
                vu -= thr[u]
                thr[u] = draw_threshold(rngs[c], kind[c], cv[c], shape[c])
                if refr_steps[c] > 0:
                    refr_left[u] = refr_steps[c]
                    vu = np.float32(0.0)
                out_u[n_out] = u
                out_b[n_out] = t
                n_out += 1
            v[u] = vu
        istate[0] = (slot + 1) % k
        istate[1] = 1
    return out_u[:n_out].copy(), out_b[:n_out].copy()
