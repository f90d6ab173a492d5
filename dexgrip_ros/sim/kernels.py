"""Compiled kernels of the simulator's step (numba, single-threaded, no fast-math).

Two parts of a world step run here, each in named stages (one function each):

* :func:`skin_step`, the taxel skin of every digit in one call
  (:mod:`dexgrip_ros.sim.skin` documents the model): contact window, MDR normal
  springs, tangential springs with Coulomb limits and slip weakening, taxel
  normals, taxel tractions (inverse Abel transform), flattening, readout.
* :func:`contact_geometry` and :func:`contact_wrench`, the world's side of the
  fingertip contact (:mod:`dexgrip_ros.sim.world`): the pads' indentation,
  tangential displacement and spin from the Bullet state; then torsion, the
  forces on pads and object and the actuator forces from the skin's totals.

The kernels keep no state of their own: every array they update is owned by
:class:`~dexgrip_ros.sim.skin.TaxelSkin` or
:class:`~dexgrip_ros.sim.world.GripperWorld` and passed in, so the step costs no
Python objects. There is no fast-math, so the order of every operation is fixed by
the code (deterministic); the per-element arithmetic follows the numpy reference
(``reference_step`` in ``test/core/sim/test_skin_kernel.py``) operation by operation,
the sums run in index order (numpy's pairwise sums and BLAS products differ from them in the last
bits). ``cache=True`` keeps the compiled code on disk (``__pycache__``): the first
call after an install or a change compiles (some 10-20 s), later processes load it
(about 1 s) on their first call; :func:`dexgrip_ros.sim.world.warm_up` makes that
call outside any timing.
"""

from __future__ import annotations

import math

import numba
import numpy as np

#: A contact point counts as slipping while its friction is saturated (traction at
#: the Coulomb limit within this relative tolerance): the slip zone of
#: Cattaneo-Mindlin. Dimensionless; a float tolerance, not a physical parameter.
AT_LIMIT = 1.0 + 1e-9
#: Keeps a spring's force magnitude away from 0 in the Coulomb shrink factor (N).
_TINY_FORCE_N = 1e-300
#: Floor of a digit's taxel shape sum (m), so that a vanishing contact divides safely.
_TINY_SUM_M = 1e-30
#: A torque on the object below this (N m) is applied as none (no couple).
_TORQUE_EPS_NM = 1e-12

# Layout of ``prm``, the skin's scalar constants (set by TaxelSkin).
P_RADIUS, P_H, P_KZ, P_KT, P_CT, P_DAMP, P_A2_INSIDE, P_FLAT_COEF, P_FLAT_N, P_T_WEAK = range(10)
N_SKIN_PRM = 10
# Columns of the skin's per-digit input ``inp`` (D, 6).
I_DELTA, I_DUX, I_DUY, I_MU_S, I_MU_D, I_RATE = range(6)
# Columns of the skin's per-digit totals ``sums`` (D, 5).
S_FN, S_FTX, S_FTY, S_RADIUS, S_SLIP = range(5)


# --------------------------------------------------------------------- skin
@numba.njit(cache=True)
def _contact_window(inp, R, h, U, S, sliding, slide_t, flat_sliding, ist, a2):
    """Stage 1: pad displacement, contact radii and the window of active springs.

    Adds the displacement increments to ``U``, writes the squared contact radii
    ``a2 = max(delta R, 0)``, and returns the number ``m`` of springs that can carry
    load this step (those inside the largest contact, plus two). Springs leaving the
    window are unloaded (anchor at the pad's position, sticking, unweakened).
    """
    D = inp.shape[0]
    M = S.shape[2]
    a2_max = 0.0
    for k in range(D):
        U[k, 0] += inp[k, I_DUX]
        U[k, 1] += inp[k, I_DUY]
        v = inp[k, I_DELTA] * R
        a2[k] = v if v > 0.0 else 0.0
        if k == 0 or a2[k] > a2_max:
            a2_max = a2[k]
    m = min(int(math.sqrt(a2_max) / h) + 2, M) if a2_max > 0.0 else 0
    m_prev = ist[0]
    ist[0] = m
    if m_prev > m:
        for k in range(D):
            for j in range(m, m_prev):
                S[0, k, j] = U[k, 0]
                S[1, k, j] = U[k, 1]
                sliding[k, j] = False
                slide_t[k, j] = 0.0
        if m == 0:
            flat_sliding[:, :] = False
    return m, a2_max


@numba.njit(cache=True)
def _normal_springs(inp, has_rate, m, prm, gbar, a2, fz, sums):
    """Stage 2: MDR normal springs with the Hunt-Crossley factor; total normal force.

    Strips inside the contact carry ``delta`` minus their mean gap, the strip the
    contact edge ``x_c = sqrt(delta R)`` crosses its partial integral; times the
    spring stiffness ``kz`` and ``max(1 + c d(delta)/dt, 0)``. ``sums[:, S_FN]`` =
    2 x the sum (the bed is one half of the profile).
    """
    D = inp.shape[0]
    R, h, kz, c = prm[P_RADIUS], prm[P_H], prm[P_KZ], prm[P_DAMP]
    for k in range(D):
        dk = inp[k, I_DELTA]
        for j in range(m):
            v = dk - gbar[j]
            fz[k, j] = v if v > 0.0 else 0.0
        x2 = a2[k]
        xc = math.sqrt(x2)
        j = int(xc / h)
        if j < m and x2 > 0.0:
            # the strip's integral of (xc^2 - x^2)/R from x0 to xc, without cancellation
            x0 = j * h
            fz[k, j] = (xc - x0) * (xc - x0) * (2.0 * xc + x0) / (3.0 * R * h)
        if has_rate:
            hc = inp[k, I_RATE] * c + 1.0
            hc = (hc if hc > 0.0 else 0.0) * kz
        else:
            hc = kz
        s = 0.0
        for j in range(m):
            fz[k, j] *= hc
            s += fz[k, j]
        sums[k, S_FN] = s * 2.0


@numba.njit(cache=True)
def _tangential_springs(inp, same_mu, dt, m, prm, U, S, sliding, slide_t, fz, ft, sums):
    """Stage 3: tangential springs with stick anchors, Coulomb limits, slip weakening.

    Trial force ``kt (U - anchor)`` (plus the optional viscous part), limited to
    ``mu fz``: mu_s to break, then falling linearly to mu_d over ``slip_weakening_s``
    of sliding (at once if 0). Springs that move are re-anchored so that they hold
    exactly the limit; ``sliding`` marks the springs at the limit (the slip zone).
    ``ft`` (2, D, m) gets the limited spring forces, ``sums[:, S_FTX:S_FTY + 1]`` the
    force of the face on the pad (-2 x their sum).
    """
    D = inp.shape[0]
    kt, ct, t_w = prm[P_KT], prm[P_CT], prm[P_T_WEAK]
    inv_kt = 1.0 / kt
    inv_tw = 1.0 / t_w if t_w > 0.0 else 0.0
    damp = ct / (kt * dt) if ct > 0.0 else 0.0
    for k in range(D):
        u0, u1 = U[k, 0], U[k, 1]
        if ct > 0.0:   # k (U - S) + c dU/dt = k (U + (c / k dt) dU - S)
            b0 = u0 + inp[k, I_DUX] * damp
            b1 = u1 + inp[k, I_DUY] * damp
        else:
            b0, b1 = u0, u1
        mu_s, mu_d = inp[k, I_MU_S], inp[k, I_MU_D]
        s0 = 0.0
        s1 = 0.0
        for j in range(m):
            f0 = (b0 - S[0, k, j]) * kt
            f1 = (b1 - S[1, k, j]) * kt
            mag = math.hypot(f0, f1) + _TINY_FORCE_N
            in_c = fz[k, j] > 0.0
            if same_mu:
                # stick iff |f| <= mu fz: the Coulomb projection is a shrink factor <= 1
                ratio = mu_s * fz[k, j] / mag
                shrink = ratio if ratio < 1.0 else 1.0
                moved = ratio < 1.0           # sliding, or out of contact (fz = 0)
                slide = ratio <= AT_LIMIT and in_c
                slide_t[k, j] = 0.0           # no weakening without mu_d < mu_s
            else:
                if t_w > 0.0:
                    w = slide_t[k, j] * inv_tw
                    w = w if w < 1.0 else 1.0
                    lim = mu_s + (mu_d - mu_s) * w
                else:
                    lim = mu_d if sliding[k, j] else mu_s
                lim *= fz[k, j]
                moved = mag > lim             # breaks or slides (all springs out of contact)
                shrink = lim / mag if moved else 1.0
                slide = mag * AT_LIMIT >= lim and in_c
                # time since breaking loose; sticking or free springs heal at once
                slide_t[k, j] = (slide_t[k, j] + dt) if (moved and in_c) else 0.0
            f0 *= shrink
            f1 *= shrink
            ft[0, k, j] = f0
            ft[1, k, j] = f1
            if moved:   # sliding springs hold the limit elastically, free ones unload
                S[0, k, j] = u0 - f0 * inv_kt
                S[1, k, j] = u1 - f1 * inv_kt
            sliding[k, j] = slide
            s0 += f0
            s1 += f1
        sums[k, S_FTX] = s0 * -2.0
        sums[k, S_FTY] = s1 * -2.0


@numba.njit(cache=True)
def _taxel_normals(a2, a2_max, prm, ur2, ucount, vr2, vcount, sums, pressure, normal_u,
                   contact_u):
    """Stage 4: taxel normal forces, the Hertz shape scaled to the MDR force.

    Per distinct taxel radius: shape ``sqrt(a^2 - r^2)``, divided by its sum over an
    infinite grid of the same pitch (over the real grid while the contact fits in
    it, else exactly over the virtual grid's radii), times the normal force.
    """
    D, nu = pressure.shape
    use_real = a2_max < prm[P_A2_INSIDE]
    kv = np.searchsorted(vr2, a2_max) if not use_real else 0
    for k in range(D):
        x2 = a2[k]
        sums[k, S_RADIUS] = math.sqrt(x2)
        vs = 0.0
        for u in range(nu):
            v = x2 - ur2[u]
            v = math.sqrt(v) if v > 0.0 else 0.0
            pressure[k, u] = v
            contact_u[k, u] = v > 0.0
            if use_real:
                vs += v * ucount[u]
        if not use_real:
            for i in range(kv):
                v = x2 - vr2[i]
                if v > 0.0:
                    vs += math.sqrt(v) * vcount[i]
        vs = vs if vs > _TINY_SUM_M else _TINY_SUM_M
        fn = sums[k, S_FN]
        for u in range(nu):
            p = pressure[k, u] / vs      # each taxel's share, summing to 1
            pressure[k, u] = p
            normal_u[k, u] = p * fn


@numba.njit(cache=True)
def _taxel_tractions(m, h, ur2, abel_t, abel_vsum, spring_of_u, ft, sliding, contact_u, sums,
                     T, resid, slip_u):
    """Stage 5: tangential traction at the taxels (inverse Abel transform of the bed).

    ``T`` (2, D, nu) = the spring forces times the transform matrix; ``resid``
    (2, D) = what the sampled transform's infinite-grid sum misses of the contact's
    tangential force (added in proportion to the pressure in the readout). A taxel
    radius slips while the spring at its radius does. The transform of the first
    ``m`` springs is exactly zero at radii beyond the last one's cell, x_m = (m + 1/2) h
    (the matrix's weights vanish there), so only the radii inside are summed.
    """
    D = ft.shape[1]
    nu = T.shape[2]
    x_m = (m + 0.5) * h * (1.0 + 1e-9)     # a margin: a radius too many costs nothing
    nu_in = 0
    while nu_in < nu and ur2[nu_in] < x_m * x_m:   # ur2 ascending
        nu_in += 1
    for c in range(2):
        for k in range(D):
            tck = T[c, k]            # 1-D views: the inner loop vectorises
            fck = ft[c, k]
            tck[:] = 0.0
            tv = 0.0
            for j in range(m):
                f = fck[j]
                tv += f * abel_vsum[j]
                row = abel_t[j]
                for u in range(nu_in):
                    tck[u] += f * row[u]
            resid[c, k] = sums[k, S_FTX + c] - tv
    for k in range(D):
        for u in range(nu):
            j = spring_of_u[u]
            j = j if j < m - 1 else m - 1
            slip_u[k, u] = sliding[k, j] and contact_u[k, u]


@numba.njit(cache=True)
def _flattening(inp, same_mu, a2, prm, flat_f, normal_u, contact_u, T, flat_b,
                flat_sliding, tf, slip_u):
    """Stage 6: flattening, a radial traction demand resisted by friction.

    Per distinct taxel radius: free demand ``flat_f (delta R)^n`` minus its stick
    anchor, limited by the friction left (``mu p - |tau|``; mu_s to break, mu_d
    while sliding). Out of contact the anchor follows the free demand, so a radius
    that touches down starts unloaded. ``tf`` gets the radial traction.
    """
    D, nu = tf.shape
    n_f = prm[P_FLAT_N]
    for k in range(D):
        free_k = a2[k] ** n_f
        mu_s, mu_d = inp[k, I_MU_S], inp[k, I_MU_D]
        for u in range(nu):
            tm = math.hypot(T[0, k, u], T[1, k, u])
            free = flat_f[u] * free_k
            trial = free - flat_b[k, u]
            if same_mu:
                mu = mu_s
            else:   # mu_s to break (for that step), mu_d while sliding
                mu = mu_d if flat_sliding[k, u] else mu_s
            left = mu * normal_u[k, u] - tm
            budget = left if left > 0.0 else 0.0         # 0 out of contact
            t = trial if trial > -budget else -budget
            t = t if t < budget else budget
            tf[k, u] = t
            flat_b[k, u] = free - t
            fs = abs(trial) * AT_LIMIT > left and contact_u[k, u]   # friction saturated
            flat_sliding[k, u] = fs
            slip_u[k, u] = slip_u[k, u] or fs


@numba.njit(cache=True)
def _readout(a2, ucount, inv, tax, pressure, normal_u, contact_u, slip_u, T, resid, tf,
             noise, noise_start, out, flags, sums):
    """Stage 7: taxel readout (gather radii to taxels, sensor noise), flags, slip share.

    ``out`` (3, D, n) = normal, shear x, shear y of the object on each taxel (MDR
    traction plus its residual, minus the inward flattening traction), plus the noise
    slice ``noise[noise_start:]`` if ``noise_start >= 0``; ``flags`` (2, D, n) =
    contact, slipping; ``sums[:, S_SLIP]`` = slipping share of contact taxels.
    """
    D, nu = pressure.shape
    n = inv.size
    for k in range(D):
        n_c = 0.0
        n_s = 0.0
        for u in range(nu):
            p = pressure[k, u]
            T[0, k, u] += resid[0, k] * p
            T[1, k, u] += resid[1, k] * p
            if contact_u[k, u]:
                n_c += ucount[u]
            if slip_u[k, u]:
                n_s += ucount[u]
        sums[k, S_SLIP] = n_s / (n_c if n_c > 1.0 else 1.0)
        x2 = a2[k]
        o0, o1, o2, g0, g1 = out[0, k], out[1, k], out[2, k], flags[0, k], flags[1, k]
        tfk, nk, t0k, t1k, sk = tf[k], normal_u[k], T[0, k], T[1, k], slip_u[k]
        er0, er1, tr2 = tax[0], tax[1], tax[2]
        for i in range(n):
            u = inv[i]
            t = tfk[u]
            o0[i] = nk[u]
            o1[i] = t0k[u] - t * er0[i]
            o2[i] = t1k[u] - t * er1[i]
            g0[i] = tr2[i] < x2
            g1[i] = sk[u]
    if noise_start >= 0:
        _add_noise(noise, noise_start, out)


@numba.njit(cache=True)
def _add_noise(noise, start, out):
    """Add the noise slice ``noise[start:start + out.size]`` to ``out`` (C order)."""
    flat = out.reshape(out.size)
    for i in range(flat.size):
        flat[i] += noise[start + i]


@numba.njit(cache=True)
def _no_contact(noise, noise_start, out, flags, sums, flat_b):
    """No digit in contact: zero totals, flags and flattening anchors; taxels = noise."""
    sums[:, :] = 0.0
    flags[:, :, :] = False
    flat_b[:, :] = 0.0
    out[:, :, :] = 0.0
    if noise_start >= 0:
        _add_noise(noise, noise_start, out)


@numba.njit(cache=True)
def skin_step(inp, same_mu, has_rate, dt, prm, gbar, abel_t, abel_vsum, ur2, ucount,
              flat_f, spring_of_u, vr2, vcount, inv, tax,
              U, S, sliding, slide_t, flat_b, flat_sliding, ist,
              noise, noise_start, out, flags, sums):
    """Advance every digit's skin by one step, in place (the stages above, in order).

    ``inp`` (D, 6): indentation (m), displacement increment x, y (m, taxel frame),
    mu_s, mu_d, indentation rate (m/s; used if ``has_rate``); ``same_mu``: mu_d is
    mu_s (no slip weakening). Constants from :class:`~dexgrip_ros.sim.skin.TaxelSkin`:
    ``prm`` (see the ``P_*`` indices), the bed's strip-mean gaps ``gbar`` (M,), the
    Abel matrix ``abel_t`` (M, nu) and its infinite-grid sums ``abel_vsum`` (M,), per
    distinct taxel radius its square ``ur2``, multiplicity ``ucount``, flattening
    coefficient ``flat_f`` and spring ``spring_of_u``; the virtual grid's squared
    radii ``vr2`` and multiplicities ``vcount``; per taxel its radius index ``inv``
    and ``tax`` (3, n) = radial unit vector x, y and squared radius. State: ``U``
    (D, 2), anchors ``S`` (2, D, M), ``sliding``/``slide_t`` (D, M), flattening
    ``flat_b``/``flat_sliding`` (D, nu), ``ist`` = (active springs,). Outputs:
    ``out`` (3, D, n) taxel forces, ``flags`` (2, D, n) contact/slipping, ``sums``
    (D, 5) normal force, tangential force x, y, contact radius, slip share.
    """
    D = inp.shape[0]
    nu = ur2.size
    a2 = np.empty(D)
    m, a2_max = _contact_window(inp, prm[P_RADIUS], prm[P_H], U, S, sliding, slide_t,
                                flat_sliding, ist, a2)
    if m == 0:   # no contact anywhere: only sensor noise
        _no_contact(noise, noise_start, out, flags, sums, flat_b)
        return
    fz = np.empty((D, m))
    ft = np.empty((2, D, m))
    _normal_springs(inp, has_rate, m, prm, gbar, a2, fz, sums)
    _tangential_springs(inp, same_mu, dt, m, prm, U, S, sliding, slide_t, fz, ft, sums)
    pressure = np.empty((D, nu))
    normal_u = np.empty((D, nu))
    contact_u = np.empty((D, nu), np.bool_)
    _taxel_normals(a2, a2_max, prm, ur2, ucount, vr2, vcount, sums, pressure, normal_u,
                   contact_u)
    T = np.empty((2, D, nu))
    resid = np.empty((2, D))
    slip_u = np.empty((D, nu), np.bool_)
    _taxel_tractions(m, prm[P_H], ur2, abel_t, abel_vsum, spring_of_u, ft, sliding, contact_u,
                     sums, T, resid, slip_u)
    tf = np.zeros((D, nu))
    if prm[P_FLAT_COEF] > 0.0:
        _flattening(inp, same_mu, a2, prm, flat_f, normal_u, contact_u, T, flat_b,
                    flat_sliding, tf, slip_u)
    _readout(a2, ucount, inv, tax, pressure, normal_u, contact_u, slip_u, T, resid, tf,
             noise, noise_start, out, flags, sums)


# -------------------------------------------------------------------- world
# Layout of ``st``, the Bullet state a step reads (GripperWorld._read_state): object
# base position, orientation (xyzw), linear and angular velocity; per pad (thumb,
# finger) and for the hand's z link: world position and linear velocity.
ST_POS, ST_ORN, ST_VEL, ST_OMEGA, ST_PADS, ST_HAND = 0, 3, 7, 10, 13, 25
N_ST = 31
# Layout of ``wprm``, the world's scalar constants (GripperWorld._build_object).
(W_RADIUS, W_DT, W_HALF_X, W_HALF_S, W_ALPHA, W_C_HERTZ, W_M_EFF, W_ZETA, W_G, W_Y_OPEN,
 W_COUPLE, W_LIFT_G, W_LOAD_DAMP, W_GRIP_DAMP, W_OPEN_SPEED, W_LIMIT_K, W_STOP_DAMP,
 W_Z_TRAVEL, W_GRIP_QMAX) = range(19)
N_WPRM = 19
# Layout of ``res``, the per-step result values the kernels write (before the skin's
# sums): object centre, orientation, pad positions (thumb, finger), hand position,
# per digit the wrench of the object on it (force, torque).
R_CENTRE, R_ORN, R_PADS, R_HAND, R_WRENCH = 0, 3, 7, 13, 16
N_RES = 28
# Layout of ``geo`` (D, 16) per digit: face normal, taxel x and y axes, pad centre,
# contact point (pad centre projected on the face), spin rate about the normal.
G_N, G_E1, G_E2, G_C, G_XC, G_SPIN = 0, 3, 6, 9, 12, 15
# Layout of ``fout``: per pad the force on it and its point; the object's two
# forces and their points; the four digit joint forces (thumb z, grip, finger z, grip).
F_PADS, F_OBJ, F_JOINTS = 0, 12, 24
N_FOUT = 28


@numba.njit(cache=True)
def quaternion_matrix(q, m):
    """Row-major rotation matrix ``m`` (9,) of quaternion ``q`` (xyzw), as Bullet does it.

    btMatrix3x3::setRotation: s = 2 / |q|^2, so a slightly unnormalised quaternion
    still gives Bullet's matrix (the one getMatrixFromQuaternion returns).
    """
    x, y, z, w = q[0], q[1], q[2], q[3]
    d = x * x + y * y + z * z + w * w
    s = 2.0 / d
    xs, ys, zs = x * s, y * s, z * s
    wx, wy, wz = w * xs, w * ys, w * zs
    xx, xy, xz = x * xs, x * ys, x * zs
    yy, yz, zz = y * ys, y * zs, z * zs
    m[0], m[1], m[2] = 1.0 - (yy + zz), xy - wz, xz + wy
    m[3], m[4], m[5] = xy + wz, 1.0 - (xx + zz), yz - wx
    m[6], m[7], m[8] = xz - wy, yz + wx, 1.0 - (xx + yy)


@numba.njit(cache=True, inline="always")
def _rot(m, v, out, o):
    """``out[o:o + 3]`` = row-major matrix ``m`` (9,) times the 3-vector ``v``."""
    out[o] = m[0] * v[0] + m[1] * v[1] + m[2] * v[2]
    out[o + 1] = m[3] * v[0] + m[4] * v[1] + m[5] * v[2]
    out[o + 2] = m[6] * v[0] + m[7] * v[1] + m[8] * v[2]


@numba.njit(cache=True)
def contact_geometry(st, face, com, wprm, inp, geo, q, res):
    """Stage "contact geometry": the skin's input and the actuators' joint state.

    From the Bullet state ``st``: per pad the indentation of the pad sphere into its
    grip face (-1 when the contact point is off the face), the displacement increment
    of the pad relative to the face over one step (relative velocity at the contact
    point on the taxel axes, times dt) and the indentation rate, written to the
    skin's input ``inp`` (D, 6); ``geo`` per pad (the ``G_*`` layout); ``q`` (8,) the
    digit joint positions and speeds (thumb z, grip, finger z, grip) derived from the
    pad and hand link states; ``res`` the object's centre, orientation, the pads' and
    the hand's positions. Then the normal damping cap (:func:`_cap_normal_damping`).
    ``face`` (D, 4, 3): normal, taxel x, taxel y, point (from the centre of mass), in
    the object's frame; ``com`` (3,) the centre of mass in the object's geometric frame.
    """
    m9 = np.empty(9)
    quaternion_matrix(st[ST_ORN:ST_ORN + 4], m9)
    R, dt = wprm[W_RADIUS], wprm[W_DT]
    px, py, pz = st[ST_POS], st[ST_POS + 1], st[ST_POS + 2]
    w = st[ST_OMEGA:ST_OMEGA + 3]
    vb = st[ST_VEL:ST_VEL + 3]
    fp = np.empty(3)
    for k in range(face.shape[0]):
        g = geo[k]
        _rot(m9, face[k, 0], g, G_N)
        _rot(m9, face[k, 1], g, G_E1)
        _rot(m9, face[k, 2], g, G_E2)
        _rot(m9, face[k, 3], fp, 0)
        fp[0] += px
        fp[1] += py
        fp[2] += pz
        o = ST_PADS + 6 * k
        n0, n1, n2 = g[G_N], g[G_N + 1], g[G_N + 2]
        c0, c1, c2 = st[o], st[o + 1], st[o + 2]
        v0, v1, v2 = st[o + 3], st[o + 4], st[o + 5]
        dist = (c0 - fp[0]) * n0 + (c1 - fp[1]) * n1 + (c2 - fp[2]) * n2
        x0, x1, x2 = c0 - n0 * dist, c1 - n1 * dist, c2 - n2 * dist
        d0, d1, d2 = x0 - fp[0], x1 - fp[1], x2 - fp[2]
        s1 = d0 * g[G_E1] + d1 * g[G_E1 + 1] + d2 * g[G_E1 + 2]
        s2 = d0 * g[G_E2] + d1 * g[G_E2 + 1] + d2 * g[G_E2 + 2]
        on_face = abs(s1) <= wprm[W_HALF_S] and abs(s2) <= wprm[W_HALF_X]
        inp[k, I_DELTA] = R - dist if on_face else -1.0
        l0, l1, l2 = x0 - px, x1 - py, x2 - pz
        r0 = v0 - vb[0] - (w[1] * l2 - w[2] * l1)     # pad velocity relative to the face
        r1 = v1 - vb[1] - (w[2] * l0 - w[0] * l2)
        r2 = v2 - vb[2] - (w[0] * l1 - w[1] * l0)
        inp[k, I_DUX] = (r0 * g[G_E1] + r1 * g[G_E1 + 1] + r2 * g[G_E1 + 2]) * dt
        inp[k, I_DUY] = (r0 * g[G_E2] + r1 * g[G_E2 + 1] + r2 * g[G_E2 + 2]) * dt
        inp[k, I_RATE] = -(r0 * n0 + r1 * n1 + r2 * n2)
        g[G_C], g[G_C + 1], g[G_C + 2] = c0, c1, c2
        g[G_XC], g[G_XC + 1], g[G_XC + 2] = x0, x1, x2
        g[G_SPIN] = -(w[0] * n0 + w[1] * n1 + w[2] * n2)
        res[R_PADS + 3 * k:R_PADS + 3 * k + 3] = st[o:o + 3]
    _cap_normal_damping(wprm, inp)
    # digit joints from the link states (thumb on -y, finger on +y of the hand axis)
    pt, pf, ph = ST_PADS, ST_PADS + 6, ST_HAND
    y_open = wprm[W_Y_OPEN]
    q[0] = st[pt + 2] - st[ph + 2]
    q[1] = st[pt + 1] - st[ph + 1] + y_open
    q[2] = st[pf + 2] - st[ph + 2]
    q[3] = st[ph + 1] + y_open - st[pf + 1]
    q[4] = st[pt + 5] - st[ph + 5]
    q[5] = st[pt + 4] - st[ph + 4]
    q[6] = st[pf + 5] - st[ph + 5]
    q[7] = st[ph + 4] - st[pf + 4]
    # readout: the object's geometric centre, orientation, the hand's position
    _rot(m9, com, fp, 0)
    res[R_CENTRE], res[R_CENTRE + 1], res[R_CENTRE + 2] = px - fp[0], py - fp[1], pz - fp[2]
    res[R_ORN:R_ORN + 4] = st[ST_ORN:ST_ORN + 4]
    res[R_HAND:R_HAND + 3] = st[ph:ph + 3]


@numba.njit(cache=True)
def _cap_normal_damping(wprm, inp):
    """Cap the skin's Hunt-Crossley damping at a damping ratio for the pad-object pair.

    The skin's factor (1 + alpha d(delta)/dt) is capped at a damping ratio of
    ``W_ZETA`` so that the explicit coupling stays stable for light objects and large
    grip forces. The cap is a smooth minimum (a 4-norm) applied to the rate: a hard
    min() kinks the damping force's rate where the cap takes over, 1-2 N/s in a fast
    grip ramp, a 0.2 mN FA-II transient.
    """
    alpha = wprm[W_ALPHA]
    if alpha <= 0.0:
        return
    c_e, m_eff = wprm[W_C_HERTZ], wprm[W_M_EFF]
    for k in range(inp.shape[0]):
        d = inp[k, I_DELTA]
        if d > 0.0:
            f_h = c_e * d ** 1.5                          # Hertz force
            c_max = 2.0 * wprm[W_ZETA] * math.sqrt(1.5 * f_h / d * m_eff)
            r = alpha * f_h / c_max
            inp[k, I_RATE] /= math.sqrt(math.sqrt(1.0 + r * r * r * r))


@numba.njit(cache=True)
def _torsion(k, fn, a, spin, wprm, mu_s, mu_d, tors):
    """Stage "torsion": the lumped torsional friction moment on pad ``k`` (N m).

    Relative spin about the normal integrated into ``tors[k, 0]``; stiffness
    (16/3) G a^3 (Hertz), Coulomb limit (3 pi/16) mu N a (Lubkin's full-slip moment),
    mu_s to break and mu_d while sliding, stick anchor ``tors[k, 1]``, sliding flag
    ``tors[k, 2]``. Out of contact the anchor follows and the moment is 0.
    """
    tors[k, 0] += spin * wprm[W_DT]
    if not fn > 0.0:
        tors[k, 1] = tors[k, 0]
        tors[k, 2] = 0.0
        return 0.0
    k_t = 16.0 / 3.0 * wprm[W_G] * a ** 3.0
    m_trial = -k_t * (tors[k, 0] - tors[k, 1])
    mu_t = mu_d if tors[k, 2] != 0.0 else mu_s
    if abs(m_trial) > 3 * math.pi / 16 * mu_t * fn * a:
        m_pad = math.copysign(3 * math.pi / 16 * mu_d * fn * a, m_trial)
        tors[k, 1] = tors[k, 0] + m_pad / k_t
        tors[k, 2] = 1.0
    else:
        m_pad = m_trial
        tors[k, 2] = 0.0
    return m_pad


@numba.njit(cache=True)
def _wrench_split(F, Tq, st, ell, fout):
    """Stage "wrench split": the object's total wrench as two forces (``fout[F_OBJ:]``).

    F/2 +- f at COM +- ell u, with u perpendicular to the torque, so that
    2 ell u x f = Tq (a couple: Bullet's applyExternalTorque has had its frames
    swapped for a multibody base, bullet3 #1949/#3950; forces are unambiguous).
    Returns whether there is anything to apply.
    """
    if not (F[0] or F[1] or F[2] or Tq[0] or Tq[1] or Tq[2]):
        return False
    tn = math.sqrt(Tq[0] ** 2 + Tq[1] ** 2 + Tq[2] ** 2)
    if tn > _TORQUE_EPS_NM:
        if abs(Tq[0]) < 0.9 * tn:
            ax0, ax1, ax2 = 1.0, 0.0, 0.0
        else:
            ax0, ax1, ax2 = 0.0, 1.0, 0.0
        u0 = Tq[1] * ax2 - Tq[2] * ax1
        u1 = Tq[2] * ax0 - Tq[0] * ax2
        u2 = Tq[0] * ax1 - Tq[1] * ax0
        un = math.sqrt(u0 ** 2 + u1 ** 2 + u2 ** 2)
        u0, u1, u2 = u0 / un, u1 / un, u2 / un
        f0 = (Tq[1] * u2 - Tq[2] * u1) / (2 * ell)
        f1 = (Tq[2] * u0 - Tq[0] * u2) / (2 * ell)
        f2 = (Tq[0] * u1 - Tq[1] * u0) / (2 * ell)
    else:
        u0, u1, u2, f0, f1, f2, ell = 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    px, py, pz = st[ST_POS], st[ST_POS + 1], st[ST_POS + 2]
    o = F_OBJ
    fout[o], fout[o + 1], fout[o + 2] = 0.5 * F[0] + f0, 0.5 * F[1] + f1, 0.5 * F[2] + f2
    fout[o + 3], fout[o + 4], fout[o + 5] = px + ell * u0, py + ell * u1, pz + ell * u2
    fout[o + 6], fout[o + 7], fout[o + 8] = 0.5 * F[0] - f0, 0.5 * F[1] - f1, 0.5 * F[2] - f2
    fout[o + 9], fout[o + 10], fout[o + 11] = px - ell * u0, py - ell * u1, pz - ell * u2
    return True


@numba.njit(cache=True)
def _actuators(cmd, q, wprm, fout):
    """Stage "actuators": the four digit joint forces (``fout[F_JOINTS:]``, N).

    Vertical: commanded load force plus gravity compensation of the digit's links,
    minus viscous actuator damping, soft end stops beyond +-``W_Z_TRAVEL``. Grip:
    commanded grip force minus damping, or (grip 0) driven open at ``W_OPEN_SPEED``;
    soft stops at 0 and ``W_GRIP_QMAX``. ``cmd`` = (grip, load thumb, load finger).
    """
    gf = cmd[0]
    k_lim, c_stop, zt, qmax = wprm[W_LIMIT_K], wprm[W_STOP_DAMP], wprm[W_Z_TRAVEL], \
        wprm[W_GRIP_QMAX]
    for k in range(2):
        qz, qy = q[2 * k], q[2 * k + 1]
        vz, vy = q[4 + 2 * k], q[4 + 2 * k + 1]
        fz = cmd[1 + k] + wprm[W_LIFT_G] - wprm[W_LOAD_DAMP] * vz
        if qz > zt:
            fz -= k_lim * (qz - zt) + c_stop * vz
        elif qz < -zt:
            fz -= k_lim * (qz + zt) + c_stop * vz
        if gf > 0.0:
            fy = gf - wprm[W_GRIP_DAMP] * vy
        else:
            fy = -wprm[W_GRIP_DAMP] * (vy + wprm[W_OPEN_SPEED])
        if qy < 0.0:
            fy -= k_lim * qy + c_stop * vy
        elif qy > qmax:
            fy -= k_lim * (qy - qmax) + c_stop * vy
        fout[F_JOINTS + 2 * k] = fz
        fout[F_JOINTS + 2 * k + 1] = fy


@numba.njit(cache=True)
def contact_wrench(sums, geo, inp, tors, wprm, cmd, q, st, res, fout, apply):
    """Forces of a step from the skin's totals: torsion, pad and object forces, actuators.

    Per pad in contact: the force of the face on the pad (normal + friction from the
    skin's totals ``sums``, taxel axes ``geo``) at the pad centre (``fout[F_PADS:]``),
    its reaction and the torsion moment summed on the object, and the wrench of the
    object on the digit about the pad centre (``res[R_WRENCH:]``). Then the object's
    wrench as two forces and the actuator forces. ``apply`` (3,) = whether the thumb
    pad, the finger pad and the object get a force this step.
    """
    F = np.zeros(3)
    Tq = np.zeros(3)
    px, py, pz = st[ST_POS], st[ST_POS + 1], st[ST_POS + 2]
    for k in range(geo.shape[0]):
        g = geo[k]
        fn, fx, fy, a = sums[k, S_FN], sums[k, S_FTX], sums[k, S_FTY], sums[k, S_RADIUS]
        m_pad = _torsion(k, fn, a, g[G_SPIN], wprm, inp[k, I_MU_S], inp[k, I_MU_D], tors)
        w = R_WRENCH + 6 * k
        if not fn > 0.0:
            res[w:w + 6] = 0.0
            apply[k] = False
            continue
        n0, n1, n2 = g[G_N], g[G_N + 1], g[G_N + 2]
        f0 = n0 * fn + g[G_E1] * fx + g[G_E2] * fy
        f1 = n1 * fn + g[G_E1 + 1] * fx + g[G_E2 + 1] * fy
        f2 = n2 * fn + g[G_E1 + 2] * fx + g[G_E2 + 2] * fy
        o = F_PADS + 6 * k
        fout[o], fout[o + 1], fout[o + 2] = f0, f1, f2
        fout[o + 3], fout[o + 4], fout[o + 5] = g[G_C], g[G_C + 1], g[G_C + 2]
        apply[k] = True
        x0, x1, x2 = g[G_XC], g[G_XC + 1], g[G_XC + 2]
        l0, l1, l2 = x0 - px, x1 - py, x2 - pz
        F[0] -= f0
        F[1] -= f1
        F[2] -= f2
        Tq[0] -= (l1 * f2 - l2 * f1) + n0 * m_pad
        Tq[1] -= (l2 * f0 - l0 * f2) + n1 * m_pad
        Tq[2] -= (l0 * f1 - l1 * f0) + n2 * m_pad
        e0, e1, e2 = x0 - g[G_C], x1 - g[G_C + 1], x2 - g[G_C + 2]
        res[w], res[w + 1], res[w + 2] = f0, f1, f2
        res[w + 3] = (e1 * f2 - e2 * f1) + n0 * m_pad
        res[w + 4] = (e2 * f0 - e0 * f2) + n1 * m_pad
        res[w + 5] = (e0 * f1 - e1 * f0) + n2 * m_pad
    apply[2] = _wrench_split(F, Tq, st, wprm[W_COUPLE], fout)
    _actuators(cmd, q, wprm, fout)
