"""Streaming population model of the four human tactile afferent classes.

After Israelsson (2002) as summarised in the thesis (§3.2): per unit a
response intensity — a weighted sum of the forces in its receptive field and
of their first time derivatives (Table 3.1) — is rectified, turned into a
firing rate (threshold, gain, optional saturation) and integrated; every time
the integral reaches the (spike-to-spike jittered) threshold a spike is
emitted and the integrator is reset by subtracting the threshold. FA-II units
see the whole digit through a recursive band-pass (245–375 Hz, 12 dB/octave).

The per-sample model — intensities, rates, integrate-and-fire, SA-II field
sums and the FA-II filter — is one compiled kernel fused over taxels and
units (:mod:`dexgrip_ros.afferents.kernels`, numba); this module sets it up,
checks the input and keeps the state (last samples, FA-II filter,
integrators, thresholds, random generators) across
:meth:`AfferentPopulation.process` calls, so a stream may be fed in blocks of
any size. No ROS in here.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from scipy import signal

from dexgrip_ros.afferents import kernels
from dexgrip_ros.afferents.params import (
    CLASS_NAMES,
    FA_I,
    FA_II,
    SA_I,
    SA_II,
    AfferentLayout,
    AfferentParamError,
    AfferentParams,
    ClassParams,
)
from dexgrip_ros.core.sensing import SpikeBlock
from dexgrip_ros.errors import UserError

__all__ = [
    "FA_I", "SA_I", "FA_II", "SA_II", "CLASS_NAMES",
    "AfferentParams", "AfferentLayout", "ClassParams", "AfferentParamError",
    "AfferentInputError", "AfferentPopulation", "SpikeBlock", "UNIT_DTYPE",
]

#: Row type of :attr:`AfferentPopulation.units`.
UNIT_DTYPE = np.dtype([("cls", np.int8), ("x_m", np.float64), ("y_m", np.float64),
                       ("row", np.int32), ("col", np.int32), ("field_taxels", np.int32)])

#: Default for ``negative_tolerance_n``: normal forces down to -5 mN are taken as
#: noise around zero (a 0.2 mN tactile sensor's; the simulator's own floor is
#: 10 nN) and clipped to 0; anything more negative is rejected as bad input.
NEG_TOL_N = 5e-3
#: Bounds of a population's grid and sampling, checked before anything is allocated.
#: Grid: 256 per side (the afferent benchmark's 100 000-unit population is 216 x 216;
#: messages are bounded tighter, to core.sensing.MAX_GRID, before they get here).
#: Pitch: 10 µm to 10 cm. dt: 10 µs (a 100 kHz sensor) to 10 ms; the FA-II band also
#: bounds dt from above through its Nyquist check.
MAX_GRID_SIDE = 256
PITCH_RANGE_M = (1e-5, 0.1)
DT_MIN_S, DT_MAX_S = 1e-5, 1e-2
_REF_DT = 1e-3  # intensity noise is specified for 1 ms samples


class AfferentInputError(UserError, ValueError):
    """A block of taxel forces was rejected; the population state is unchanged."""


def _sa_ii_centres(n: int, stride: int) -> np.ndarray:
    if stride <= 0:
        return np.zeros(0, dtype=int)
    k = (n - 1) // stride + 1
    off = (n - 1 - (k - 1) * stride) // 2
    return off + stride * np.arange(k)


@functools.lru_cache(maxsize=16)
def _fa_ii_filter(order: int, lo_hz: float, hi_hz: float, dt: float) -> tuple[np.ndarray, ...]:
    """The FA-II band-pass (second-order sections) and its unit steady state.

    Designed once per (order, band, dt) and shared (read-only) by every population:
    the design costs about 4 ms, which a node would otherwise pay on the first
    message of every digit after each scene reset.
    """
    sos = signal.butter(order, [lo_hz, hi_hz], btype="bandpass", fs=1.0 / dt, output="sos")
    zi = signal.sosfilt_zi(sos)            # steady state per unit input
    sos.setflags(write=False)
    zi.setflags(write=False)
    return sos, zi


class AfferentPopulation:
    """The afferents of one digit, fed with its taxel force frames.

    Parameters
    ----------
    rows, cols: taxel grid of the digit.
    pitch_m:    taxel pitch (receptive-field centres in the unit table).
    dt:         sample period (s); at most 1/(2·375 Hz) so the FA-II band fits.
    params:     :class:`AfferentParams` (defaults: physiological rates).
    seed:       seed of the noise; same seed and input → identical spikes.
    layout:     :class:`AfferentLayout` (default one FA-I and one SA-I per
                taxel, SA-II every 3 taxels with 21-taxel fields, one FA-II).
    negative_tolerance_n: normal forces in [-tol, 0) are sensor noise and
                clipped to 0; below -tol the block is rejected.

    Units are ordered FA-I (taxel-major), SA-I, SA-II, FA-II; :attr:`units`
    is a structured array with ``cls`` (FA_I=0, SA_I=1, FA_II=2, SA_II=3),
    receptive-field centre ``x_m``/``y_m`` (m, origin at the grid centre,
    x along columns, y along rows), ``row``/``col`` of the centre taxel and
    ``field_taxels``.

    """

    def __init__(self, rows: int, cols: int, pitch_m: float = 1e-3, dt: float = 1e-3,
                 params: AfferentParams | None = None, seed: int = 0,
                 layout: AfferentLayout | None = None,
                 negative_tolerance_n: float = NEG_TOL_N) -> None:
        for name, v in (("rows", rows), ("cols", cols)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) \
                    or not 1 <= v <= MAX_GRID_SIDE:
                raise AfferentParamError(f"{name}: expected an integer in 1..{MAX_GRID_SIDE}, "
                                         f"got {v!r}")
        self.rows, self.cols = int(rows), int(cols)
        if not (isinstance(pitch_m, (int, float)) and PITCH_RANGE_M[0] <= pitch_m
                <= PITCH_RANGE_M[1]):
            raise AfferentParamError(f"pitch_m: expected {PITCH_RANGE_M[0]:g}..{PITCH_RANGE_M[1]:g}"
                                     f" m, got {pitch_m!r}")
        if not (isinstance(dt, (int, float)) and DT_MIN_S <= dt <= DT_MAX_S):
            raise AfferentParamError(f"dt: expected {DT_MIN_S:g}..{DT_MAX_S:g} s, got {dt!r}")
        self.pitch_m, self.dt = float(pitch_m), float(dt)
        self.params = params if params is not None else AfferentParams()
        if not isinstance(self.params, AfferentParams):
            raise AfferentParamError("params: expected AfferentParams")
        self.layout = layout if layout is not None else AfferentLayout()
        if not isinstance(self.layout, AfferentLayout):
            raise AfferentParamError("layout: expected AfferentLayout")
        if isinstance(seed, bool) or int(seed) != seed or seed < 0:
            raise AfferentParamError(f"seed: expected an integer >= 0, got {seed!r}")
        self.seed = int(seed)
        if not (isinstance(negative_tolerance_n, (int, float))
                and math.isfinite(negative_tolerance_n) and negative_tolerance_n >= 0):
            raise AfferentParamError(
                f"negative_tolerance_n: expected a number >= 0, got {negative_tolerance_n!r}")
        self.negative_tolerance_n = float(negative_tolerance_n)
        nyq = 0.5 / self.dt
        lo, hi = self.params.fa_ii_band_hz
        if hi >= nyq:
            raise AfferentParamError(
                f"dt={self.dt:g} s: Nyquist {nyq:g} Hz must exceed the FA-II band edge {hi:g} Hz")
        for code in CLASS_NAMES:
            cp = self.params.by_code(code)
            if cp.max_rate_hz is not None and cp.max_rate_hz * self.dt >= 1.0:
                raise AfferentParamError(
                    f"{CLASS_NAMES[code]}.max_rate_hz={cp.max_rate_hz:g} must be below 1/dt")
        self._build_units()
        self._sos, self._zi_unit = _fa_ii_filter(self.params.fa_ii_order, lo, hi, self.dt)
        self._k = max(1, int(round(self.params.deriv_window_s / self.dt)))
        self._class_arrays()
        self.reset()

    # ------------------------------------------------------------------ setup
    def _build_units(self) -> None:
        R, C, L = self.rows, self.cols, self.layout
        n_tax = R * C
        rr, cc = np.divmod(np.arange(n_tax), C)
        blocks = []

        def rows_for(cls_code: int, r: np.ndarray, c: np.ndarray, nfield: int) -> np.ndarray:
            u = np.zeros(r.size, dtype=UNIT_DTYPE)
            u["cls"] = cls_code
            u["row"], u["col"] = r, c
            u["x_m"] = (c - (C - 1) / 2.0) * self.pitch_m
            u["y_m"] = (r - (R - 1) / 2.0) * self.pitch_m
            u["field_taxels"] = nfield
            return u

        # taxel index of each FA-I / SA-I unit (taxel-major, k units per taxel)
        self._fa1_taxel = np.repeat(np.arange(n_tax), L.fa_i_per_taxel)
        self._sa1_taxel = np.repeat(np.arange(n_tax), L.sa_i_per_taxel)
        blocks.append(rows_for(FA_I, rr[self._fa1_taxel], cc[self._fa1_taxel], 1))
        blocks.append(rows_for(SA_I, rr[self._sa1_taxel], cc[self._sa1_taxel], 1))
        # SA-II: centres on a sparser lattice, field = disc of radius² <= r2
        cr = _sa_ii_centres(R, L.sa_ii_stride)
        ccn = _sa_ii_centres(C, L.sa_ii_stride)
        gr, gc = np.meshgrid(cr, ccn, indexing="ij")
        gr, gc = gr.ravel(), gc.ravel()
        nfield = [int(np.count_nonzero((rr - r0) ** 2 + (cc - c0) ** 2 <= L.sa_ii_radius2))
                  for r0, c0 in zip(gr, gc, strict=True)]  # setup only
        n2 = gr.size
        # fields as CSR index lists: taxels _sa2_idx[_sa2_ptr[j]:_sa2_ptr[j+1]] for unit j
        # (unsigned: no negative-index handling in the kernel's gathers)
        self._sa2_ptr = np.concatenate([[0], np.cumsum(nfield, dtype=np.int64)]).astype(np.int64)
        self._sa2_idx = np.concatenate(
            [np.flatnonzero((rr - r0) ** 2 + (cc - c0) ** 2 <= L.sa_ii_radius2)
             for r0, c0 in zip(gr, gc, strict=True)] or [np.zeros(0, int)]).astype(np.uint32)
        blocks.append(rows_for(SA_II, gr, gc, 0))
        if n2:
            blocks[-1]["field_taxels"] = np.asarray(nfield, dtype=np.int32)
        nf = L.fa_ii_units
        u = rows_for(FA_II, np.full(nf, (R - 1) // 2), np.full(nf, (C - 1) // 2), n_tax)
        u["x_m"], u["y_m"] = 0.0, 0.0
        blocks.append(u)
        self.units = np.concatenate(blocks)
        self.units.flags.writeable = False
        n1, s1 = self._fa1_taxel.size, self._sa1_taxel.size
        self._slices = {
            FA_I: slice(0, n1),
            SA_I: slice(n1, n1 + s1),
            SA_II: slice(n1 + s1, n1 + s1 + n2),
            FA_II: slice(n1 + s1 + n2, n1 + s1 + n2 + nf),
        }
        self.n_units = int(self.units.size)
        self._cls = self.units["cls"].astype(np.int64)
        self._lay = (n_tax, L.fa_i_per_taxel, L.sa_i_per_taxel, int(n2), int(nf))

    @property
    def unit_class(self) -> np.ndarray:
        return self.units["cls"]

    def class_slice(self, code: int) -> slice:
        """Unit-index range of a class (``FA_I``, ``SA_I``, ``SA_II``, ``FA_II``)."""
        return self._slices[code]

    # ------------------------------------------------------------------ state
    def reset(self, seed: int | None = None) -> None:
        """Back to the state after construction (same seed unless one is given).

        Integrators, thresholds, the previous samples, the FA-II filter, the
        clock and the random generators are all reset, so a reset population
        repeats its spikes exactly for the same input.
        """
        if seed is not None:
            if isinstance(seed, bool) or int(seed) != seed or seed < 0:
                raise AfferentParamError(f"seed: expected an integer >= 0, got {seed!r}")
            self.seed = int(seed)
        ss = np.random.SeedSequence(self.seed)
        # one generator per class (indexed by class code): thresholds and intensity noise
        self._rngs = tuple(np.random.default_rng(s) for s in ss.spawn(len(CLASS_NAMES)))
        n_tax, k = self.rows * self.cols, self._k
        n2 = self._lay[3]
        self._v = np.zeros(self.n_units, dtype=np.float32)
        self._thr = np.empty(self.n_units, dtype=np.float32)
        kind, cv, shape = self._cls_p[:3]
        kernels.draw_thresholds(self._rngs, self._cls, kind, cv, shape, self._thr)
        self._refr_left = np.zeros(self.n_units, dtype=np.int32)
        self._ring = np.zeros((k, 3, n_tax), dtype=np.float32)  # last k samples (Z, Y, X)
        self._ring2 = np.zeros((k, 3, n2), dtype=np.float32)  # last k SA-II field sums
        self._ring_gap = np.zeros(k)
        self._zi = np.zeros((self._sos.shape[0], 2, 3))  # FA-II filter state
        self._fstate = np.zeros(5)  # gap time, its value at the last sample, last band-pass
        self._istate = np.zeros(2, dtype=np.int64)  # ring slot, started
        self._t_next: float | None = None
        self.samples_processed = 0
        # run_block's compiled entry for this state's argument types (:meth:`process`)
        self._run_entry = None

    @property
    def time_next(self) -> float | None:
        """Time (s) the next sample is expected at, or None before the first block."""
        return self._t_next

    def _class_arrays(self) -> None:
        """Per-class coefficients and constants of the kernel, indexed by class code."""
        dt, p = self.dt, self.params
        self._coef = np.zeros((4, 6), dtype=np.float32)
        self._offset = np.zeros(4, dtype=np.float32)
        self._cap = np.full(4, np.inf, dtype=np.float32)
        kind = np.zeros(4, dtype=np.int64)
        cv = np.ones(4)
        shape = np.ones(4)
        noise_amp = np.zeros(4, dtype=np.float32)
        refr_steps = np.zeros(4, dtype=np.int32)
        for code in CLASS_NAMES:
            cp = p.by_code(code)
            # static terms are integrated over dt; derivative features are raw
            # differences over kk samples, so d/dt·dt leaves 1/kk
            kk = 1 if code == FA_II else self._k
            for i, w in enumerate(cp.weights):
                self._coef[code, i] = w * cp.gain * (dt if i % 2 == 0 else 1.0 / kk)
            self._offset[code] = cp.threshold * cp.gain * dt
            if cp.max_rate_hz is not None:
                self._cap[code] = cp.max_rate_hz * dt
            if cp.isi_model == "gamma":
                kind[code] = kernels.EXPONENTIAL if cp.isi_cv == 1.0 else kernels.GAMMA
            else:
                kind[code] = kernels.GAUSSIAN
            cv[code] = cp.isi_cv
            shape[code] = 1.0 / cp.isi_cv ** 2
            # Israelsson's intensity noise: sd for 1 ms samples, scaled by sqrt(1 ms/dt)
            noise_amp[code] = cp.noise * cp.gain * math.sqrt(_REF_DT / dt) * dt
            refr_steps[code] = int(np.rint(cp.refractory_s / dt))
        self._cls_p = (kind, cv, shape, noise_amp, refr_steps)
        self._use_noise = bool(np.any(noise_amp > 0))

    # ------------------------------------------------------------ validation
    def _validate(self, normal, shear_x, shear_y, t0):
        """Shape and time checks (the values are checked by :meth:`_load`)."""
        arrs = []
        for name, a in (("normal", normal), ("shear_x", shear_x), ("shear_y", shear_y)):
            try:
                a = np.asarray(a)
            except (TypeError, ValueError):
                raise AfferentInputError(f"{name}: not a numeric array") from None
            if a.dtype.kind not in "fiu":
                raise AfferentInputError(f"{name}: expected numbers, got dtype {a.dtype}")
            if a.ndim == 2:
                a = a[None]
            if a.ndim != 3:
                raise AfferentInputError(
                    f"{name}: expected shape (T, rows, cols) or (rows, cols), got {a.shape}")
            arrs.append(a)
        if len({a.shape for a in arrs}) != 1:
            shapes = ", ".join(f"{n} {a.shape}" for n, a in
                               zip(("normal", "shear_x", "shear_y"), arrs, strict=True))
            raise AfferentInputError(f"inconsistent shapes: {shapes}")
        T, R, C = arrs[0].shape
        if (R, C) != (self.rows, self.cols):
            raise AfferentInputError(
                f"grid changed: expected {self.rows}x{self.cols} taxels, got {R}x{C}"
                " (make a new AfferentPopulation for a new grid)")
        gap = 0.0
        if t0 is None:
            t_start = self._t_next if self._t_next is not None else 0.0
        else:
            try:
                t_start = float(t0)
            except (TypeError, ValueError):
                raise AfferentInputError(f"t0: expected a time in s, got {t0!r}") from None
            if not math.isfinite(t_start):
                raise AfferentInputError(f"t0: expected a finite time, got {t0!r}")
            if self._t_next is not None:
                if t_start < self._t_next - 0.5 * self.dt:
                    raise AfferentInputError(
                        f"time went backwards: block starts at {t_start:.6f} s, expected "
                        f">= {self._t_next:.6f} s (call reset() for a new stream)")
                if t_start > self._t_next + 0.5 * self.dt:
                    gap = t_start - self._t_next
                else:
                    t_start = self._t_next
        n_tax = R * C
        # Z, Y, X as [T, n_tax] views (no copy)
        zyx = [arrs[0].reshape(T, n_tax), arrs[2].reshape(T, n_tax), arrs[1].reshape(T, n_tax)]
        return zyx, T, t_start, gap

    def _load(self, zyx) -> list[np.ndarray]:
        """The frames as C-contiguous float32 [T, n_tax] (Z, Y, X), values checked."""
        with np.errstate(over="ignore", invalid="ignore"):
            F = [np.ascontiguousarray(a, dtype=np.float32) for a in zyx]
        zmin, finite = kernels.check_block(*F)
        tol = self.negative_tolerance_n
        if zmin < -tol:
            raise AfferentInputError(
                f"normal: negative force {zmin:.3g} N (below -{tol:g} N sensor noise)")
        if not finite:
            for name, c in (("normal", 0), ("shear_x", 2), ("shear_y", 1)):
                ok = np.all(np.isfinite(zyx[c]), axis=1)
                if not ok.all():
                    raise AfferentInputError(f"{name}: contains NaN or inf (sample "
                                             f"{int(np.argmin(ok))} of the block)")
            raise AfferentInputError("forces out of range (|F| > 3e38 N)")
        return F

    # -------------------------------------------------------------- process
    def process(self, normal, shear_x, shear_y, t0: float | None = None) -> SpikeBlock:
        """Feed a block of samples; returns its spikes.

        normal, shear_x, shear_y: arrays [T, rows, cols] (or [rows, cols] for
        one sample) of taxel forces in N, sampled every ``dt``. ``t0`` is the
        time of the first sample; ``None`` continues the previous block (the
        first block then starts at 0). A gap (``t0`` later than expected) is
        allowed: nothing is integrated during it and the first derivative
        spans it. Bad input raises :class:`AfferentInputError` and leaves the
        state untouched. Use :meth:`SpikeBlock.dense` for a bool matrix.
        """
        zyx, T, t_start, gap = self._validate(normal, shear_x, shear_y, t0)
        dt = self.dt
        if T == 0:
            e = np.zeros(0, dtype=np.int32)
            return SpikeBlock(e, e.copy(), 0, self.n_units, t_start, dt)
        Z, Y, X = self._load(zyx)  # raises before any state is touched
        # one kernel call: the state arrays and the generators are updated in place
        args = (Z, Y, X, float(gap), dt, self._k, self._lay, self._sa2_ptr, self._sa2_idx,
                self._sos, self._zi_unit, float(self.params.fa_ii_contact_n),
                self.params.fa_ii_combine == "vector", self._coef, self._offset, self._cap,
                self._cls_p, self._cls, self._use_noise, self._ring, self._ring2,
                self._ring_gap, self._zi, self._fstate, self._istate, self._v, self._thr,
                self._refr_left, self._rngs)
        # The frames are the only arguments whose numba type can change between calls
        # (_load makes them C-contiguous float32 [T, n_tax]; a read-only or unaligned
        # buffer passes through as such); every other one is this population's own
        # state, of fixed types until reset(). Frames that are writable and aligned go
        # straight to the compiled code found on the first such call (the dispatcher's
        # typing of the Generators is ≈ 40 µs a call); any others take the dispatcher.
        plain = all(a.flags.writeable and a.flags.aligned for a in (Z, Y, X))
        run = self._run_entry if plain else None
        if run is not None:
            u_idx, b_idx = run(*args)
        else:
            u_idx, b_idx = kernels.run_block(*args)
            if plain:
                self._run_entry = kernels.compiled_entry(kernels.run_block, args)
        self._t_next = t_start + T * dt
        self.samples_processed += T
        return SpikeBlock(u_idx, b_idx, T, self.n_units, t_start, dt)

    def _sa2_sums(self, F: np.ndarray) -> np.ndarray:
        """SA-II field sums [3, n, n_sa2] of F [3, n, R*C] (the kernel's summation)."""
        out = np.empty((3, F.shape[1], self._lay[3]), dtype=np.float32)
        for t in range(F.shape[1]):
            frame = np.ascontiguousarray(F[:, t], dtype=np.float32)
            sums = np.empty(out[:, t].shape, dtype=np.float32)
            kernels.field_sums(self._sa2_ptr, self._sa2_idx, frame, sums)
            out[:, t] = sums
        return out
