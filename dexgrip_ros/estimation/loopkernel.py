"""The in-loop slip estimator's per-tick input, in one compiled call (numba).

:class:`~dexgrip_ros.estimation.loop.LoopSlipEstimator` calls :func:`tick_inputs`
once per update: it adds the spike block's bins to the digit's spike-count buffer and
writes the network's input -- :func:`~dexgrip_ros.estimation.loopdata.window_features`
of the window, :func:`~dexgrip_ros.estimation.loopdata.force_features` of the block's
last taxel frame and :func:`~dexgrip_ros.estimation.loopdata.memory_features` after
the block -- for that one pattern. Those dataset functions are the definition; this is
their streaming form, **bit for bit the same numbers** (tested on recorded and
generated blocks in ``test/core/estimation/test_loop_fast.py``):

* spike counts are whole numbers, so the window's sums are exact in any order;
* every float sum over a frame's taxels is numpy's own pairwise summation
  (:func:`_pairwise_sum`, the algorithm of numpy's ``add.reduce`` on a contiguous
  row: blocks of <= 128 in eight accumulators, halves above that);
* the rest is the same IEEE operations (``*``, ``+``, ``/``, ``sqrt``, ``hypot``,
  ``log1p`` of the C library, comparisons, max/min) in the same order, with no
  fast-math (no reassociation, no fused multiply-add).

The network's forward pass is not here: it stays numpy's
(:class:`~dexgrip_ros.estimation.inference._NumpyMLP`, BLAS and numpy's tanh), so the
estimate is the same as before this kernel existed. ``cache=True`` keeps the machine
code on disk; :func:`warm_up` (called when an estimator is built) makes the first
call, which loads or compiles it, outside any tick.

Why compiled: the per-tick input is some 60 small numpy calls (1-2 µs each, more
when the machine is shared), ≈ 100-150 µs per digit and tick; one call does it in
a few µs (docs/BENCHMARKS.md, "Estimators").
"""

from __future__ import annotations

import math

import numba
import numpy as np

#: numpy's pairwise summation block (``PW_BLOCKSIZE`` in numpy's loops_utils.h)
_PW_BLOCK = 128

# Layout of the integer state ``st`` (LoopSlipEstimator keeps it between calls)
S_END, S_HEADS_END, S_HEADS_N, S_SAMPLES, S_HAS_TOP = range(5)
N_STATE = 5
#: :func:`tick_inputs`'s return value for a spike outside the block's bins or units
BAD_SPIKE = -1


@numba.njit(cache=True)
def _block_sum(a, lo, n):  # pragma: no cover - compiled
    """The sum of a block of ``n`` <= 128 values, as numpy's: eight accumulators."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    stop = n - n % 8
    while i < stop:
        j = lo + i
        r0 += a[j]
        r1 += a[j + 1]
        r2 += a[j + 2]
        r3 += a[j + 3]
        r4 += a[j + 4]
        r5 += a[j + 5]
        r6 += a[j + 6]
        r7 += a[j + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@numba.njit(cache=True)
def _pairwise_sum(a, n):  # pragma: no cover - compiled
    """The sum of ``a[:n]`` (float64) with numpy's rounding (its pairwise summation).

    numpy: a block of <= 128 values is :func:`_block_sum`; a longer run is split at
    half its length rounded down to a multiple of 8 and the halves' sums added. The
    recursion is walked with an explicit stack (numba cannot cache a recursive
    function).
    """
    if n <= _PW_BLOCK:
        return _block_sum(a, 0, n)
    # pending nodes (lo, n, combine?) and the values of finished ones
    nodes = np.empty((192, 3), np.int64)
    vals = np.empty(96)
    top, nv = 0, 0
    nodes[0, 0], nodes[0, 1], nodes[0, 2] = 0, n, 0
    top = 1
    while top:
        top -= 1
        lo, m, combine = nodes[top, 0], nodes[top, 1], nodes[top, 2]
        if combine:
            nv -= 1
            vals[nv - 1] = vals[nv - 1] + vals[nv]        # left + right
        elif m <= _PW_BLOCK:
            vals[nv] = _block_sum(a, lo, m)
            nv += 1
        else:
            m2 = m // 2
            m2 -= m2 % 8
            nodes[top, 0], nodes[top, 1], nodes[top, 2] = lo, m, 1
            nodes[top + 1, 0], nodes[top + 1, 1], nodes[top + 1, 2] = lo + m2, m - m2, 0
            nodes[top + 2, 0], nodes[top + 2, 1], nodes[top + 2, 2] = lo, m2, 0
            top += 3
    return vals[0]


@numba.njit(cache=True)
def _frame_sums(normal, shear_x, shear_y, s, work):  # pragma: no cover - compiled
    """Frame ``s`` into ``work`` rows (max(p, 0), qx, qy); their sums P, Qx, Qy."""
    rows, cols = normal.shape[1], normal.shape[2]
    k = 0
    for r in range(rows):
        for c in range(cols):
            p = np.float64(normal[s, r, c])
            work[0, k] = p if p > 0.0 else 0.0      # np.maximum(p, 0.0) (p is finite)
            work[1, k] = np.float64(shear_x[s, r, c])
            work[2, k] = np.float64(shear_y[s, r, c])
            k += 1
    n = rows * cols
    return _pairwise_sum(work[0], n), _pairwise_sum(work[1], n), _pairwise_sum(work[2], n)


@numba.njit(cache=True)
def _head(normal, shear_x, shear_y, s, contact_n, work):  # pragma: no cover - compiled
    """loopdata.force_head of frame ``s``: P, |Q|/P."""
    P, sx, sy = _frame_sums(normal, shear_x, shear_y, s, work)
    return P, math.hypot(sx, sy) / max(P, contact_n)


@numba.njit(cache=True)
def tick_inputs(bin_index, unit_index, n_bins, channels, spikes, window, halves,
                normal, shear_x, shear_y, contact_n, levels, tick_bins, windows, heads,
                top, work, st, x):  # pragma: no cover - compiled
    """Advance one digit's state by a block; the network's input into ``x``.

    ``spikes`` [rows, C] int64: per-bin channel counts, oldest first, the window its
    rows [st[S_END] - window, st[S_END]). ``normal``/``shear_*`` [samples, rows, cols]
    (float32) of the block, or 0 samples when the model reads no forces. ``heads``
    [rows, 2]: P, |Q|/P at the tick ends, rows [end - n, end) with end, n =
    st[S_HEADS_END], st[S_HEADS_N] (n at most max(windows) + 1); ``top`` [2] their
    largest since the reset (valid once st[S_HAS_TOP]). Returns 0, or
    :data:`BAD_SPIKE` (nothing changed) for a spike outside the block.
    """
    C = spikes.shape[1]
    W = window
    m = min(n_bins, W)                    # the block's last m bins stay in the window
    off = n_bins - m
    n_units = channels.size
    for k in range(bin_index.size):
        if bin_index[k] >= n_bins or unit_index[k] >= n_units or bin_index[k] < 0 \
                or unit_index[k] < 0:
            return BAD_SPIKE
    e = st[S_END]
    if e + m > spikes.shape[0]:           # compact: the window's last bins to the front
        for i in range(W - m):
            for c in range(C):
                spikes[i, c] = spikes[e - (W - m) + i, c]
        e = W - m
    for i in range(e, e + m):
        for c in range(C):
            spikes[i, c] = 0
    for k in range(bin_index.size):
        b = np.int64(bin_index[k]) - off
        if b >= 0:
            spikes[e + b, channels[unit_index[k]]] += 1
    e += m
    st[S_END] = e
    # window_features: the W bins up to the block's end in equal halves, oldest first
    h = W // halves
    for j in range(halves):
        lo = e - W + j * h
        for c in range(C):
            total = 0
            for i in range(lo, lo + h):
                total += spikes[i, c]
            x[j * C + c] = math.log1p(np.float64(total))
    samples = normal.shape[0]
    if samples == 0:
        return 0
    # force_features of the block's last frame
    f = halves * C
    P, sx, sy = _frame_sums(normal, shear_x, shear_y, samples - 1, work)
    Q = math.hypot(sx, sy)
    x[f] = P
    x[f + 1] = Q
    x[f + 2] = Q / max(P, contact_n)
    n = normal.shape[1] * normal.shape[2]
    rmax = 0.0
    nc = 0
    for k in range(n):
        p = work[0, k]                        # max(p, 0) is p on contact (p > contact_n)
        if p > contact_n:
            qx, qy = work[1, k], work[2, k]
            mag = qx * qx
            mag += qy * qy
            r = math.sqrt(mag) / p
            nc += 1
        else:
            r = 0.0
        work[0, k] = r                        # the ratio (0 off contact)
        if r > rmax:
            rmax = r
    x[f + 3] = rmax
    x[f + 4] = math.log1p(np.float64(nc))
    L = levels.size
    for j in range(L):
        if rmax > 0:
            thr = levels[j] * rmax
            cnt = 0
            for k in range(n):
                if work[0, k] >= thr:
                    cnt += 1
            x[f + 5 + j] = np.float64(cnt) / np.float64(max(nc, 1))
        else:
            x[f + 5 + j] = 0.0
    if windows.size == 0:
        return 0
    # memory_features after this block: P, |Q|/P at every tick end since the reset
    g = f + 5 + L
    now0, now1 = x[f], x[f + 2]
    W1 = windows.max() + 1                        # tick ends the memory reads
    start = st[S_SAMPLES]
    st[S_SAMPLES] = start + samples
    first = (tick_bins - 1 - start) % tick_bins     # the block's first tick-end sample
    last_is_end = first < samples and (samples - 1 - first) % tick_bins == 0
    if first < samples:
        n_ends = (samples - 1 - first) // tick_bins + 1
        keep = min(n_ends, W1)
        he, hn = st[S_HEADS_END], st[S_HEADS_N]
        if he + keep > heads.shape[0]:                # compact: the newest heads first
            old = min(hn, W1 - keep)
            for i in range(old):
                heads[i, 0] = heads[he - old + i, 0]
                heads[i, 1] = heads[he - old + i, 1]
            he = old
            hn = old
        for q in range(n_ends):
            s = first + q * tick_bins
            if s == samples - 1:
                a0, a1 = now0, now1
            else:
                a0, a1 = _head(normal, shear_x, shear_y, s, contact_n, work)
            if st[S_HAS_TOP] == 0:
                top[0], top[1] = a0, a1
                st[S_HAS_TOP] = 1
            else:
                top[0] = max(top[0], a0)
                top[1] = max(top[1], a1)
            if q >= n_ends - keep:
                heads[he, 0] = a0
                heads[he, 1] = a1
                he += 1
                hn = min(hn + 1, W1)
        st[S_HEADS_END], st[S_HEADS_N] = he, hn
    he, hn = st[S_HEADS_END], st[S_HEADS_N]
    if st[S_HAS_TOP] == 0:
        t0, t1 = now0, now1
    else:
        t0, t1 = top[0], top[1]
    if not last_is_end:                    # the block's last sample is a row of its own
        t0, t1 = max(t0, now0), max(t1, now1)
    x[g] = now0 - t0
    x[g + 1] = now1 - t1
    x[g + 2] = t1
    # rows newest first: (this sample if not a tick end), then the stored heads; per
    # window w the extremes of rows 0..w (those there are)
    extra = 0 if last_is_end else 1
    n_rows = hn + extra
    for j in range(windows.size):
        upto = min(windows[j], n_rows - 1)
        hi0, hi1, lo0, lo1 = now0, now1, now0, now1   # row 0 is now (or its tick end)
        for r in range(1, upto + 1):
            i = he - 1 - (r - extra)
            a0, a1 = heads[i, 0], heads[i, 1]
            hi0, hi1 = max(hi0, a0), max(hi1, a1)
            lo0, lo1 = min(lo0, a0), min(lo1, a1)
        x[g + 3 + 4 * j] = now0 - hi0
        x[g + 4 + 4 * j] = now1 - hi1
        x[g + 5 + 4 * j] = now0 - lo0
        x[g + 6 + 4 * j] = now1 - lo1
    return 0


_warm = False


def warm_up() -> None:
    """Load (or compile) :func:`tick_inputs` for the arrays the streams carry, once.

    The afferent model's spike indices are int32, a decoded AfferentSpikes' uint32
    (``msgconv.spikes_from_msg``); taxel frames are float32, C-ordered and writable in
    both. Any other kind of array compiles its own version on its first use.
    """
    global _warm
    if _warm:
        return
    n_channels, rows, cols = 2, 2, 2
    for idx in (np.int32, np.uint32):
        taxels = np.zeros((1, rows, cols), np.float32)
        tick_inputs(np.zeros(1, idx), np.zeros(1, idx), 1, np.zeros(1, np.int64),
                    np.zeros((8, n_channels), np.int64), 2, 2, taxels, taxels, taxels, 5e-3,
                    np.ones(1), 1, np.ones(1, np.int64), np.zeros((4, 2)), np.zeros(2),
                    np.zeros((3, rows * cols)), np.zeros(N_STATE, np.int64),
                    np.zeros(2 * n_channels + 6 + 7))
    _warm = True
