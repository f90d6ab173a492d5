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

Axisymmetric quantities are computed once per distinct taxel radius and gathered
to the taxels at the end. The step of every digit is one compiled kernel
(:func:`dexgrip_ros.sim.kernels.skin_step`, its stages named there); this module
builds the constant tables and owns the state and output arrays, which every step
updates in place (``normal``, ``shear_x``, ... are views of ``out``, ``flags`` and
``sums``: copy what must outlive the next step). The numpy implementation the kernel
replaced is the reference it is tested against (``reference_step`` in
``test/core/sim/test_skin_kernel.py``).
Forces are the forces the object exerts on the skin, in the pad's contact frame:
x along the grid columns (the longitudinal line), y along the rows, z the pad's
outward normal (normal forces >= 0).
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

import numpy as np

from dexgrip_ros.errors import SpecError
from dexgrip_ros.sim import kernels

# The grid must lie on the cap of the pad: every taxel within this share of R.
#: The tactile sensor of the node graph (N rms per taxel and force component): a
#: 0.2 mN array, of the order of capacitive fingertip arrays' resolution. sim_node
#: reads with it, and the estimators' lifts and grasps were generated with it
#: (estimation/loopdata.py, graspdata.py), so every network reads the sensor it was
#: trained on. SkinConfig's own default is a 10 nN numerical floor (experiments,
#: closed-form validation).
SENSOR_NOISE_N = 2e-4
PAD_FOOTPRINT = 0.9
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
    ``slipping`` are ground truth (slipping: the taxel's friction is saturated).
    """

    normal_n: np.ndarray
    shear_x_n: np.ndarray
    shear_y_n: np.ndarray
    contact: np.ndarray
    slipping: np.ndarray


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
        self.gbar = ((x_lo + h) ** 3 - x_lo ** 3) / (3.0 * R * h)   # strip-mean gap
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
        self.a2_inside = float(vr2[outside].min())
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
        self.vr2 = vr2
        self.vcount = vcount.astype(float)
        # flattening demand coefficient A E* (see module docstring)
        n_f = cfg.flatten_exponent
        rho = np.linspace(0.0, 1.0 - 1e-9, 20001)
        peak = float(np.max(rho * (1.0 - rho ** (2 * n_f)) / np.sqrt(1.0 - rho ** 2)))
        self.flat_coef = cfg.flatten_ratio / ((math.pi / 2) * 0.1 ** n_f * peak) * cfg.E_star
        # demand as a taxel force, times (a^2 = delta R)^n
        self.flat_f = self.flat_coef * (self.ur / R) / R ** (2 * n_f) * self.area
        self.flat_n = n_f
        # per taxel: radial unit vector (x, y) and squared radius, for the readout
        self.tax = np.ascontiguousarray(np.vstack([self.er, self.tr2[None, :]]))
        prm = np.zeros(kernels.N_SKIN_PRM)
        prm[[kernels.P_RADIUS, kernels.P_H, kernels.P_KZ, kernels.P_KT, kernels.P_CT,
             kernels.P_DAMP, kernels.P_A2_INSIDE, kernels.P_FLAT_COEF, kernels.P_FLAT_N,
             kernels.P_T_WEAK]] = (R, h, self.kz, self.kt, self.ct, cfg.normal_damping_s_m,
                                   self.a2_inside, self.flat_coef, n_f, cfg.slip_weakening_s)
        self.prm = prm
        self.U = None
        self.reseed(seed)
        self.reset()

    # ------------------------------------------------------------------ state
    def reseed(self, seed: int) -> None:
        """Reseed the sensor noise: a seeded Gaussian table sliced at random offsets."""
        self.rng = np.random.default_rng(seed)
        self._offsets = random.Random(seed)    # slice offsets into the noise table
        self.noise_table = self.cfg.noise_n * self.rng.standard_normal(
            max(1 << 16, 48 * self.n_digits * self.tr.size))   # >= 16 windows, cache-sized

    def reset(self) -> None:
        """Unload every spring and zero the outputs (the arrays stay the same objects)."""
        d, m, n, nu = self.n_digits, self.cfg.mdr_springs, self.tr.size, self.ur.size
        if getattr(self, "U", None) is None:
            self._allocate(d, m, n, nu)
        for a in (self.U, self.S, self.sliding, self.slide_t, self.flat_b, self.flat_sliding,
                  self.ist, self.out, self.flags, self.sums, self.inp):
            a[...] = 0

    def _allocate(self, d: int, m: int, n: int, nu: int) -> None:
        """The skin's state and outputs, allocated once; every step updates them in place."""
        self.U = np.zeros((d, 2))          # pad displacement relative to the face
        self.S = np.zeros((2, d, m))       # 1-D spring anchors (component, digit, spring)
        self.sliding = np.zeros((d, m), bool)
        self.slide_t = np.zeros((d, m))    # time each sliding spring has slid (s)
        self.flat_b = np.zeros((d, nu))    # flattening anchors per taxel radius (N)
        self.flat_sliding = np.zeros((d, nu), bool)
        self.ist = np.zeros(1, np.int64)   # springs in the active window
        self.inp = np.zeros((d, 6))        # per-digit step input (kernels.I_* columns)
        self.delta = self.inp[:, kernels.I_DELTA]   # the last step's indentation (m)
        # outputs: taxel forces (normal, shear x, shear y), flags (contact, slipping),
        # per-digit totals (normal, tangential x, y, contact radius, slip share)
        self.out = np.zeros((3, d, n))
        self.flags = np.zeros((2, d, n), bool)
        self.sums = np.zeros((d, 5))
        self.normal, self.shear_x, self.shear_y = self.out
        self.contact, self.slipping = self.flags
        self.force_n = self.sums[:, kernels.S_FN]
        self.force_t = self.sums[:, kernels.S_FTX:kernels.S_FTY + 1]
        self.contact_radius = self.sums[:, kernels.S_RADIUS]
        self._slip_fraction = self.sums[:, kernels.S_SLIP]
        # the kernel's arguments before and after the noise offset, bound once
        self._args_in = (self.prm, self.gbar, self.abel_t, self.abel_vsum, self.ur2,
                         self.ucount, self.flat_f, self.spring_of_u, self.vr2, self.vcount,
                         self.inv, self.tax, self.U, self.S, self.sliding, self.slide_t,
                         self.flat_b, self.flat_sliding, self.ist)
        self._args_out = (self.out, self.flags, self.sums)

    # ------------------------------------------------------------------- step
    def noise_start(self, k: int) -> int:
        """Offset of this step's ``k`` noise samples in the noise table (-1: no noise)."""
        if self.cfg.noise_n <= 0.0:
            return -1
        return self._offsets.randrange(self.noise_table.size - k)   # (Generator: 2 µs)

    def step(self, delta: np.ndarray, dU: np.ndarray, mu_s: np.ndarray,
             mu_d: np.ndarray | None = None, delta_rate: np.ndarray | None = None,
             dt: float = 1e-3) -> None:
        """Advance all digits by one step.

        ``delta`` (D,) indentation, ``dU`` (D, 2) tangential displacement increment of
        the pad relative to the face (taxel x, y), ``mu_s``/``mu_d`` (D,) friction
        (``mu_d`` None or the same object: equal to ``mu_s``, no slip weakening),
        ``delta_rate`` (D,) indentation rate for the normal damping (None: none).
        """
        inp = self.inp
        inp[:, kernels.I_DELTA] = delta
        inp[:, kernels.I_DUX:kernels.I_DUY + 1] = dU
        inp[:, kernels.I_MU_S] = mu_s
        same_mu = mu_d is None or mu_d is mu_s
        inp[:, kernels.I_MU_D] = mu_s if same_mu else mu_d
        if delta_rate is not None:
            inp[:, kernels.I_RATE] = delta_rate
        self.advance(same_mu, delta_rate is not None, dt)

    def advance(self, same_mu: bool, has_rate: bool, dt: float) -> None:
        """The step from the input already in ``self.inp`` (the world writes it there)."""
        kernels.skin_step(self.inp, same_mu, has_rate, float(dt), *self._args_in,
                          self.noise_table, self.noise_start(self.out.size), *self._args_out)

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
