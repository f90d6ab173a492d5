"""Taxel skin of a curved elastic fingertip pad: contact mechanics on a taxel grid.

Model (see ``docs/SIM.md``):

* **Normal contact**: Hertz contact of a spherical pad (radius R, E, nu) on a flat
  rigid face, computed with the method of dimensionality reduction (MDR, Popov & Hess):
  a 1-D bed of independent springs of normal stiffness E* dx on the equivalent profile
  g(x) = x^2 / R.  Line load q_z(x) = E* (delta - x^2/R); total force
  (4/3) E* R^1/2 delta^3/2; 3-D pressure p(r) = (2 E*/(pi R)) sqrt(a^2 - r^2).
* **Tangential contact**: the same 1-D bed carries tangential springs of stiffness
  G* dx (G* = 4 G / (2 - nu)), each with a 2-D stick anchor and a Coulomb limit
  (mu_s to break, falling to mu_d over ``slip_weakening_s`` of sliding).  Each spring
  stands for a strip of the bed and loads as the contact edge crosses it, so the
  total normal force is Hertz's exactly and smooth in the indentation.  The MDR maps
  the 1-D state exactly to the axisymmetric 3-D solution: under a monotonic load it
  is Cattaneo-Mindlin (stick radius c = a (1 - Q/muP)^1/3, slipping area fraction
  1 - (1 - Q/muP)^2/3) and it follows arbitrary loading histories
  (Mindlin-Deresiewicz).  3-D tractions at each taxel radius come from the inverse
  Abel transform of the 1-D line load (a fixed matrix; its few-% sampling residual
  is added in proportion to the pressure, so the taxels sum to the contact force
  exactly); a taxel slips while the 1-D spring at its radius is at the Coulomb limit
  (the slip zone).
* **Flattening**: under large indentation the curved surface flattens against the
  face and its points are pushed radially outwards (free radial traction demand
  A E* (r/R)((delta/R)^n - (delta_touch/R)^n), n = ``flatten_exponent``, zero at the
  moment each point touches down, delta_touch = r^2/R).  Friction resists it per
  taxel radius with its own stick anchor: stick while the demand is below the friction
  left, mu p - |tau_MDR|, slide outwards otherwise.
  This is what makes the shear pattern of a pure press depend on mu (thesis §5.2).

Everything is vectorised over digits and taxels (axisymmetric quantities once per
distinct taxel radius); a step costs some 60 numpy calls regardless of grid size.
Forces are the forces the object exerts on the skin, in the pad's contact frame:
x along the grid columns (the longitudinal line), y along the rows, z the pad's
outward normal (normal forces >= 0).
"""

from __future__ import annotations

import bisect
import math
import random
from dataclasses import dataclass

import numpy as np

from dexgrip_ros.errors import SpecError

# The grid must lie on the cap of the pad: every taxel within this share of R.
PAD_FOOTPRINT = 0.9
# A contact point counts as slipping while its friction is saturated (traction at the
# Coulomb limit within this relative tolerance): the slip zone of Cattaneo-Mindlin.
_AT_LIMIT = 1.0 + 1e-9
# The 1-D MDR bed spans contact radii up to this share of R (about 70 N of load).
MDR_SPAN = 0.75


@dataclass
class SkinConfig:
    """Fingertip pad and taxel grid.

    ``rows`` x ``cols`` taxels at ``pitch_m`` centred on the apex of a spherical pad of
    radius ``radius_m`` (columns run along the longitudinal, load-bearing line).
    ``noise_n`` is seeded Gaussian noise per taxel and force component.  The taxels
    are the fingertip's receptor sites, not a tactile sensor, so the default is a
    numerical floor (10 nN) far below every afferent threshold; set it to a sensor's
    noise (e.g. 2e-4 N) to emulate one, which hides a lift-off from FA-II.
    ``slip_weakening_s``: after a spring breaks loose at mu_s its friction falls
    linearly to mu_d over this much sliding time (0: at once, a force step per spring).
    ``tangential_damping_s``: viscous time constant of the sticking tangential springs
    (0 by default: sliding springs cannot carry it, so it turns every re-stick into a
    force step).
    ``flatten_ratio`` is the peak flattening shear demand over the Coulomb limit at
    mu = 1 and indentation delta = 0.1 R (the final state of the thesis's press);
    0 gives a plain Hertz/Cattaneo-Mindlin pad.  The demand grows as
    (delta/R)^``flatten_exponent``, so it matters under large indentation only.
    """

    rows: int = 19
    cols: int = 19
    pitch_m: float = 1e-3
    radius_m: float = 0.025
    E: float = 0.18e6
    nu: float = 0.48
    noise_n: float = 1e-8
    flatten_ratio: float = 1.5
    flatten_exponent: float = 4.0
    mdr_springs: int = 150
    normal_damping_s_m: float = 3.0
    tangential_damping_s: float = 0.0
    slip_weakening_s: float = 0.03

    def validate(self) -> SkinConfig:
        for name in ("rows", "cols", "mdr_springs"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise SpecError(f"skin: {name} must be a positive integer, got {v!r}")
        for name in ("pitch_m", "radius_m", "E"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise SpecError(f"skin: {name} must be positive, got {v!r}")
        if not (isinstance(self.nu, (int, float)) and 0.0 <= self.nu < 0.5):
            raise SpecError(f"skin: nu must be in [0, 0.5), got {self.nu!r}")
        if not (isinstance(self.flatten_exponent, (int, float))
                and 1.0 <= self.flatten_exponent <= 6.0):
            raise SpecError(f"skin: flatten_exponent must be in [1, 6], "
                            f"got {self.flatten_exponent!r}")
        for name in ("noise_n", "flatten_ratio", "normal_damping_s_m", "tangential_damping_s",
                     "slip_weakening_s"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise SpecError(f"skin: {name} must be >= 0, got {v!r}")
        if self.rows > 64 or self.cols > 64:
            raise SpecError(f"skin: grid {self.rows}x{self.cols} exceeds 64x64 taxels")
        half = 0.5 * self.pitch_m * math.hypot(self.rows - 1, self.cols - 1)
        if half > PAD_FOOTPRINT * self.radius_m:
            raise SpecError(
                f"skin: a {self.rows}x{self.cols} grid at {self.pitch_m * 1e3:g} mm pitch "
                f"reaches {half * 1e3:.1f} mm from the apex, beyond the pad "
                f"({PAD_FOOTPRINT * self.radius_m * 1e3:.1f} mm for radius "
                f"{self.radius_m * 1e3:g} mm)")
        return self

    # derived moduli
    @property
    def E_star(self) -> float:
        return self.E / (1.0 - self.nu ** 2)

    @property
    def G(self) -> float:
        return self.E / (2.0 * (1.0 + self.nu))

    @property
    def G_star(self) -> float:
        return 4.0 * self.G / (2.0 - self.nu)

    @property
    def max_contact_radius_m(self) -> float:
        return PAD_FOOTPRINT * self.radius_m

    def indentation_for_force(self, force_n: float) -> float:
        """Hertz indentation delta giving normal force ``force_n``."""
        return (3.0 * force_n / (4.0 * self.E_star * math.sqrt(self.radius_m))) ** (2.0 / 3.0)

    def taxel_xy(self) -> tuple[np.ndarray, np.ndarray]:
        """Taxel centre coordinates (rows, cols) in metres, x along columns."""
        xs = (np.arange(self.cols) - (self.cols - 1) / 2.0) * self.pitch_m
        ys = (np.arange(self.rows) - (self.rows - 1) / 2.0) * self.pitch_m
        x, y = np.meshgrid(xs, ys)
        return x, y


@dataclass
class TaxelFrame:
    """One digit's taxel readings at one instant, arrays of shape (rows, cols).

    Forces in newtons exerted by the object on each taxel, in the pad frame
    (x longitudinal along columns, y along rows, z outward normal); ``contact`` and
    ``slipping`` are ground truth (slipping: the taxel's stick anchor moved this step).
    """

    normal_n: np.ndarray
    shear_x_n: np.ndarray
    shear_y_n: np.ndarray
    contact: np.ndarray
    slipping: np.ndarray

    @property
    def slip_fraction(self) -> float:
        n = int(self.contact.sum())
        return float((self.slipping & self.contact).sum()) / n if n else 0.0


def _abel_matrix(r: np.ndarray, x: np.ndarray, h: float) -> np.ndarray:
    """Matrix C with tau(r) = C @ q, the inverse Abel transform of a line load q(x).

    q is sampled at cell centres x_j = (j + 1/2) h, zero beyond the last one;
    tau(r) = -(1/pi) int_r^inf q'(x) / sqrt(x^2 - r^2) dx with q' piecewise constant.
    """
    m = x.size
    lo = x[None, :]
    hi = np.append(x[1:], x[-1] + h)[None, :]
    rr = r[:, None]
    lo_c = np.maximum(lo, rr)
    hi_c = np.maximum(hi, rr)

    def k(z: np.ndarray) -> np.ndarray:
        return np.log(z + np.sqrt(np.maximum(z * z - rr * rr, 0.0)))

    w = np.where(hi > rr, k(hi_c) - k(lo_c), 0.0)  # (n_r, m) interval weights
    diff = np.zeros((m, m))  # (q_{j+1} - q_j) / h, with q_m = 0
    idx = np.arange(m)
    diff[idx, idx] = -1.0 / h
    diff[idx[:-1], idx[:-1] + 1] = 1.0 / h
    return -(w @ diff) / math.pi


class TaxelSkin:
    """Batched contact state and taxel readings for ``n_digits`` pads."""

    def __init__(self, config: SkinConfig | None = None, n_digits: int = 2, seed: int = 0):
        self.cfg = cfg = (config or SkinConfig()).validate()
        self.n_digits = n_digits
        R = cfg.radius_m
        # 1-D MDR bed on [0, x_max]
        self.h = h = MDR_SPAN * cfg.radius_m / cfg.mdr_springs
        self.x = (np.arange(cfg.mdr_springs) + 0.5) * h
        # each spring stands for the strip [i h, (i + 1) h] of the bed: its normal force
        # is E* times the strip's integral of max(delta - x^2/R, 0), so a spring loads
        # smoothly as the contact edge crosses its strip (the sum is Hertz's force
        # exactly, with no kink in the force rate each time a spring touches down)
        x_lo = np.arange(cfg.mdr_springs) * h
        self._gbar = ((x_lo + h) ** 3 - x_lo ** 3) / (3.0 * R * h)   # strip-mean gap
        self.kz = cfg.E_star * h       # normal stiffness per spring (N/m per m of indentation)
        self.kt = cfg.G_star * h       # tangential stiffness per spring
        self.ct = cfg.tangential_damping_s * self.kt
        # taxels
        self.area = cfg.pitch_m ** 2
        self._shape = (cfg.rows, cfg.cols)
        tx, ty = cfg.taxel_xy()
        self.tx, self.ty = tx.ravel(), ty.ravel()
        self.tr = np.hypot(self.tx, self.ty)
        self.tr2 = self.tr ** 2
        with np.errstate(invalid="ignore", divide="ignore"):
            self.er = np.where(self.tr > 0, np.stack([self.tx, self.ty]) / self.tr, 0.0)
        r2 = np.round((self.tr / cfg.pitch_m) ** 2 * 4).astype(np.int64)
        uniq, self.inv = np.unique(r2, return_inverse=True)
        self.ur = np.sqrt(uniq / 4.0) * cfg.pitch_m  # unique taxel radii
        self.ur2 = self.ur ** 2
        self.ucount = np.bincount(self.inv.ravel(), minlength=uniq.size).astype(float)
        self.inv = self.inv.ravel()
        # inverse Abel transform, scaled to give minus the force on a taxel from the
        # spring forces (line load = spring force / h), stored transposed (M, n_u)
        self.abel_t = np.ascontiguousarray(
            (_abel_matrix(self.ur, self.x, h) * (-self.area / h)).T)
        self.spring_of_u = np.minimum((self.ur / h).astype(np.int64), cfg.mdr_springs - 1)
        # virtual infinite grid with the same pitch/parity: normalises taxel normals so
        # that they add up to the contact force whenever the grid covers the contact
        n_v = int(math.ceil(MDR_SPAN * R / cfg.pitch_m)) + 1
        vx = (np.arange(-n_v, n_v + 1) + (0.0 if cfg.cols % 2 else 0.5)) * cfg.pitch_m
        vy = (np.arange(-n_v, n_v + 1) + (0.0 if cfg.rows % 2 else 0.5)) * cfg.pitch_m
        vr2 = (vx[None, :] ** 2 + vy[:, None] ** 2).ravel()
        # contacts smaller than the nearest virtual taxel outside the real grid sum the
        # same over both grids (the real grid is the virtual one's centre)
        outside = ((np.abs(vx)[None, :] > np.abs(tx).max() * (1 + 1e-9))
                   | (np.abs(vy)[:, None] > np.abs(ty).max() * (1 + 1e-9))).ravel()
        self._a2_inside = float(vr2[outside].min())
        vu, vcount = np.unique(np.round(vr2 / cfg.pitch_m ** 2 * 4).astype(np.int64),
                               return_counts=True)
        vr2 = vu / 4.0 * cfg.pitch_m ** 2
        # the same for the tangential traction: the virtual grid's total taxel force
        # per spring force, used to make a covering grid's shear sum to the contact's
        # tangential force (the sampled Abel transform is off by a few % otherwise)
        self.abel_vsum = (vcount.astype(float) @ _abel_matrix(np.sqrt(vr2), self.x, h)) \
            * (-self.area / h)
        # that grid's distinct squared radii (ascending) and their multiplicities, for
        # the exact sum of sqrt(a^2 - r^2) over it (a table interpolated in a would put
        # mN glitches into the taxel sum each time a ring of taxels touches down)
        self._vr2 = vr2
        self._vr2_list = vr2.tolist()
        self._vcount = vcount.astype(float)
        # flattening demand coefficient A E* (see module docstring)
        n_f = cfg.flatten_exponent
        rho = np.linspace(0.0, 1.0 - 1e-9, 20001)
        peak = float(np.max(rho * (1.0 - rho ** (2 * n_f)) / np.sqrt(1.0 - rho ** 2)))
        self.flat_coef = cfg.flatten_ratio / ((math.pi / 2) * 0.1 ** n_f * peak) * cfg.E_star
        # demand as a taxel force, times (a^2 = delta R)^n
        self.flat_f = self.flat_coef * (self.ur / R) / R ** (2 * n_f) * self.area
        self._spring_idx: dict[int, np.ndarray] = {}
        self.flat_n = n_f
        self.reseed(seed)
        self.reset()

    # ------------------------------------------------------------------ state
    def reseed(self, seed: int) -> None:
        """Reseed the sensor noise: a seeded Gaussian table sliced at random offsets."""
        self.rng = np.random.default_rng(seed)
        self._offsets = random.Random(seed)    # slice offsets into the noise table
        self._noise_table = self.cfg.noise_n * self.rng.standard_normal(
            max(1 << 16, 48 * self.n_digits * self.tr.size))   # >= 16 windows, cache-sized

    def reset(self) -> None:
        d, m = self.n_digits, self.cfg.mdr_springs
        self.U = np.zeros((d, 2))          # pad displacement relative to the face
        self.S = np.zeros((2, d, m))       # 1-D spring anchors (component, digit, spring)
        self._m_act = m
        self.sliding = np.zeros((d, m), bool)
        self.slide_t = np.zeros((d, m))    # time each sliding spring has slid (s)
        nu = self.ur.size                  # flattening state per distinct taxel radius
        self.flat_b = np.zeros((d, nu))    # flattening anchors (force units)
        self.flat_sliding = np.zeros((d, nu), bool)
        self._slip_fraction = np.zeros(d)
        self.delta = np.zeros(d)
        self._zero_outputs()

    def _zero_outputs(self) -> None:
        d, n = self.n_digits, self.tr.size
        self.force_n = np.zeros(d)
        self.force_t = np.zeros((d, 2))
        self.contact_radius = np.zeros(d)
        self.normal = np.zeros((d, n))
        self.shear_x = np.zeros((d, n))
        self.shear_y = np.zeros((d, n))
        self.contact = np.zeros((d, n), bool)
        self.slipping = np.zeros((d, n), bool)

    # ------------------------------------------------------------------- step
    def _noise(self, k: int) -> np.ndarray:
        """K noise samples (N): a random slice of a seeded Gaussian table (cheap per step)."""
        start = self._offsets.randrange(self._noise_table.size - k)   # (Generator: 2 µs)
        return self._noise_table[start:start + k]

    def step(self, delta: np.ndarray, dU: np.ndarray, mu_s: np.ndarray,
             mu_d: np.ndarray | None = None, delta_rate: np.ndarray | None = None,
             dt: float = 1e-3) -> None:
        """Advance all digits by one step.

        ``delta`` (D,) indentation, ``dU`` (D, 2) tangential displacement increment of
        the pad relative to the face (taxel x, y), ``mu_s``/``mu_d`` (D,) friction
        (``mu_d`` None: equal to ``mu_s``),
        ``delta_rate`` (D,) indentation rate for the normal damping.
        """
        cfg = self.cfg
        D = self.n_digits
        if not isinstance(delta, np.ndarray):
            delta = np.asarray(delta, float)
        if not isinstance(dU, np.ndarray):
            dU = np.asarray(dU, float)
        self.delta = delta
        self.U = U = self.U + dU
        a2 = delta * cfg.radius_m
        np.maximum(a2, 0.0, out=a2)
        a2_max = max(a2.tolist())
        m = min(int(math.sqrt(a2_max) / self.h) + 2, cfg.mdr_springs) if a2_max > 0 else 0
        m_prev, self._m_act = self._m_act, m
        if m_prev > m:  # springs leaving the window: unload them
            self.S[:, :, m:m_prev] = U.T[:, :, None]
            self.sliding[:, m:m_prev] = False
            self.slide_t[:, m:m_prev] = 0.0
            if m == 0:
                self.flat_sliding[...] = False
        if m == 0:   # no contact anywhere: only sensor noise
            self._no_contact()
            return
        same_mu = mu_d is None or mu_d is mu_s
        mu_s = np.asarray(mu_s, float).reshape(-1, 1)
        mu_d = mu_s if same_mu else np.asarray(mu_d, float).reshape(-1, 1)
        UT = U.T[:, :, None]                                                     # (2, D, 1)
        # --- normal: MDR springs with Hunt-Crossley damping factor
        # strips inside the contact: delta - mean gap; outside: 0; the strip the
        # contact edge x_c = sqrt(delta R) crosses: its partial integral, per digit
        fz = delta[:, None] - self._gbar[:m]
        np.maximum(fz, 0.0, out=fz)
        h, R = self.h, cfg.radius_m
        for k, x2 in enumerate(a2.tolist()):
            xc = math.sqrt(x2)
            j = int(xc / h)
            if j < m and x2 > 0.0:
                # the strip's integral of (xc^2 - x^2)/R from x0 to xc, without cancellation
                x0 = j * h
                fz[k, j] = (xc - x0) * (xc - x0) * (2.0 * xc + x0) / (3.0 * R * h)
        if delta_rate is None:
            fz *= self.kz
        else:
            c, kz = cfg.normal_damping_s_m, self.kz
            hc = np.asarray(delta_rate, float) * c
            hc += 1.0
            np.maximum(hc, 0.0, out=hc)
            hc *= kz
            fz *= hc[:, None]                                                     # (D, m)
        in_c = fz > 0.0
        self.force_n = fn = fz.sum(axis=1) * 2.0
        # --- tangential: vector springs with stick anchors and Coulomb limits
        S = self.S[:, :, :m]
        if self.ct > 0.0:   # k (U - S) + c dU/dt = k (U + (c / k dt) dU - S)
            ft = (U + dU * (self.ct / (self.kt * dt))).T[:, :, None] - S
        else:
            ft = UT - S
        ft *= self.kt
        mag = np.hypot(ft[0], ft[1])
        mag += 1e-300
        sliding = self.sliding[:, :m]
        if same_mu:
            # stick iff |f| <= mu fz: the Coulomb projection is a shrink factor <= 1
            ratio = mu_s * fz
            ratio /= mag
            shrink = np.minimum(ratio, 1.0)
            moved = ratio < 1.0           # sliding, or out of contact (fz = 0)
            slide = ratio <= _AT_LIMIT    # at the Coulomb limit: in the slip zone
            slide &= in_c
            self.slide_t[:, :m] = 0.0     # no weakening without mu_d < mu_s
        else:
            # mu_s to break; then the limit falls linearly from mu_s to mu_d over the
            # first slip_weakening_s of sliding (0: at once).  Weakening over time rather
            # than slip distance: a slip-weakening spring softer than its weakening rate
            # snaps (the same instant drop), whichever distance is chosen.
            slide_t = self.slide_t[:, :m]
            t_w = cfg.slip_weakening_s
            if t_w > 0.0:
                w = np.minimum(slide_t * (1.0 / t_w), 1.0)
                lim = mu_s + (mu_d - mu_s) * w
            else:
                lim = np.where(sliding, mu_d, mu_s)
            lim *= fz
            moved = mag > lim                 # breaks or slides (all springs out of contact)
            shrink = lim / mag
            shrink = np.where(moved, shrink, 1.0)   # sliding springs carry the limit
            slide = mag * _AT_LIMIT >= lim    # friction saturated
            slide &= in_c
            # time since breaking loose; sticking or free springs heal at once
            slide_t += dt
            slide_t *= moved & in_c
        ft *= shrink
        # anchors: sliding springs hold exactly the dynamic limit elastically,
        # springs out of contact are unloaded
        np.copyto(S, UT - ft * (1.0 / self.kt), where=moved)
        sliding[...] = slide
        self.force_t = ft.sum(axis=2).T * -2.0   # force of the face on the pad, (D, 2)
        # Everything below is axisymmetric: computed once per distinct taxel radius
        # (u-space, exact for a grid centred on the apex) and gathered to taxels at the end.
        # --- taxel normal forces (Hertz shape, scaled to the MDR force)
        a = np.sqrt(a2)
        self.contact_radius = a
        shape = a2[:, None] - self.ur2
        np.maximum(shape, 0.0, out=shape)
        np.sqrt(shape, out=shape)                                              # (D, n_u)
        # sum of shape over a full grid: over the real one while the contact fits in it
        vsum = shape @ self.ucount if a2_max < self._a2_inside else self._vsum(a2)
        np.maximum(vsum, 1e-30, out=vsum)
        pressure = shape / vsum[:, None]          # each taxel's share, summing to 1 (D, n_u)
        normal = pressure * fn[:, None]
        contact = shape > 0.0
        # --- MDR tangential traction at the taxels (inverse Abel transform)
        ftr = ft.reshape(2 * D, m)
        T = ftr @ self.abel_t[:m]                                  # taxel force, (2D, n_u)
        tv = ftr @ self.abel_vsum[:m]                              # its infinite-grid sum
        # the sampled transform's sum misses the contact force by a few % of the
        # springs' forces: add the residual in proportion to the pressure, so that the
        # taxels sum to the contact's tangential force exactly (a scale factor would
        # flip the pattern when the springs' forces nearly cancel, as after a reversal)
        resid = self.force_t.T.ravel() - tv                        # (2D,): x per digit, y
        idx = self._spring_idx.get(m)
        if idx is None:
            idx = self._spring_idx[m] = np.minimum(self.spring_of_u, m - 1)
        slipping = slide.take(idx, axis=1)
        slipping &= contact
        # --- flattening: radial demand resisted by friction (force units).  Out of
        # contact the anchor follows the free demand, so a radius that touches down
        # starts unloaded.
        if self.flat_coef > 0.0:
            tm = np.hypot(T[:D], T[D:])                                    # |tau| (D, n_u)
            free = self.flat_f * (a2 ** self.flat_n)[:, None]
            trial = free - self.flat_b
            # friction left for the flattening: mu p minus the tangential traction
            # (negative where the sampled traction already exceeds the limit)
            if same_mu:
                left = mu_s * normal
            else:   # mu_s to break (for that step), mu_d while sliding
                left = np.where(self.flat_sliding, mu_d, mu_s) * normal
            left -= tm
            budget = np.maximum(left, 0.0)           # 0 out of contact
            tf = np.minimum(np.maximum(trial, -budget), budget)
            self.flat_b = free - tf
            fslide = np.abs(trial) * _AT_LIMIT > left          # friction saturated
            fslide &= contact
            self.flat_sliding = fslide
            slipping |= fslide
        else:
            tf = np.zeros_like(normal)
        # --- slip share of contact taxels, per digit
        n_c, n_s = (np.concatenate([contact, slipping]) @ self.ucount).reshape(2, D)
        self._slip_fraction = n_s / np.maximum(n_c, 1.0)
        # --- gather to taxels: force of the object on each taxel, plus sensor noise
        # (the flattening budget used the sampled transform)
        T.reshape(2, D, -1)[...] += resid.reshape(2, D, 1) * pressure
        g = np.concatenate([normal, T, tf]).take(self.inv, axis=1)      # (4D, n)
        out = g[:3 * D].reshape(3, D, -1)              # normal, shear x, shear y
        out[1:] -= g[None, 3 * D:] * self.er[:, None, :]
        if cfg.noise_n > 0.0:
            out += self._noise(out.size).reshape(out.shape)   # already scaled
        self.normal = out[0]
        self.shear_x = out[1]
        self.shear_y = out[2]
        self.slipping = slipping.take(self.inv, axis=1)
        self.contact = self.tr2 < a2[:, None]

    def _vsum(self, a2: np.ndarray) -> np.ndarray:
        """Sum of sqrt(a^2 - r^2) over the virtual grid (its taxels with r < a), exact."""
        k = bisect.bisect_left(self._vr2_list, max(a2.tolist()))   # (np.searchsorted: 8 µs)
        s = a2[:, None] - self._vr2[:k]
        np.maximum(s, 0.0, out=s)
        return np.maximum(np.sqrt(s, out=s) @ self._vcount[:k], 1e-30)

    def _no_contact(self) -> None:
        d, n = self.n_digits, self.tr.size
        self.force_n = np.zeros(d)
        self.force_t = np.zeros((d, 2))
        self.contact_radius = np.zeros(d)
        self.flat_b = np.zeros_like(self.flat_b)
        self._slip_fraction = np.zeros(d)
        if self.cfg.noise_n > 0.0:
            z = self._noise(3 * d * n).reshape(3, d, n).copy()   # never a view of the table
            self.normal, self.shear_x, self.shear_y = z[0], z[1], z[2]
        else:
            self.normal, self.shear_x, self.shear_y = (np.zeros((d, n)) for _ in range(3))
        self.contact = np.zeros((d, n), bool)
        self.slipping = np.zeros((d, n), bool)

    # ---------------------------------------------------------------- readout
    def frame(self, digit: int) -> TaxelFrame:
        shape = self._shape
        return TaxelFrame(self.normal[digit].reshape(shape),
                          self.shear_x[digit].reshape(shape),
                          self.shear_y[digit].reshape(shape),
                          self.contact[digit].reshape(shape),
                          self.slipping[digit].reshape(shape))

    def slip_fraction(self) -> np.ndarray:
        """Share of contact taxels that slip, per digit (0 without contact)."""
        return self._slip_fraction

    def area_slip_fraction(self) -> np.ndarray:
        """Slipping share of the contact *area* from the 1-D bed (grid independent)."""
        a = self.contact_radius
        in_c = self.x[None, :] < a[:, None]
        # stick radius = outermost non-sliding spring in contact
        stick = in_c & ~self.sliding
        c = np.where(stick.any(axis=1), (stick * self.x[None, :]).max(axis=1) + self.h / 2, 0.0)
        c = np.minimum(c, a)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(a > 0, 1.0 - (c / a) ** 2, 0.0)
