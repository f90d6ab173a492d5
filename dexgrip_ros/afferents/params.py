"""Parameters of the afferent population model (no ROS, no simulator).

Units used throughout
---------------------
* forces in N (per taxel), force derivatives in N/s, time in s;
* *intensity* ``f`` is Israelsson's weighted sum (thesis §3.2, Table 3.1):
  ``f = k1·|Fz| + k2·|dFz/dt| + k3·|Fy| + k4·|dFy/dt| + k5·|Fx| + k6·|dFx/dt|``
  (terms are full-wave rectified so that fast-adapting units answer both the
  application and the removal of a stimulus);
* the firing rate of a unit is ``r = gain · max(f − threshold, 0)`` imp/s,
  optionally clipped at ``max_rate_hz``; an integrate-and-fire
  neuron with a unit threshold (jittered from spike to spike, see ``isi_cv``)
  turns ``r`` into spikes.

The defaults and where their values come from are documented in
``docs/AFFERENTS.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

from dexgrip_ros.core.sensing import CLASS_NAMES, FA_I, FA_II, SA_I, SA_II
from dexgrip_ros.errors import UserError

#: Integer codes of the four afferent classes (as published in unit tables; the codes
#: and names themselves live in core.sensing, the shared vocabulary).
CLASS_CODES: dict[str, int] = {v: k for k, v in CLASS_NAMES.items()}

#: Order of the six terms in a weight vector (thesis Table 3.1 columns).
WEIGHT_TERMS = ("Z", "dZ", "Y", "dY", "X", "dX")

#: Table 3.1 (Israelsson 2002, thesis §3.2 l. 414-419), columns WEIGHT_TERMS.
TABLE_3_1: dict[str, tuple[float, ...]] = {
    "FA_I": (0.0, 2.5, 0.0, 1.5, 0.0, 1.5),
    "SA_I": (8.0, 1.0, 5.0, 0.5, 2.0, 0.25),
    "FA_II": (1.1, 0.0, 0.0, 0.0, 0.0, 0.0),
    "SA_II": (6.5, 0.2, 2.5, 0.2, 2.5, 0.2),
}


#: Default FA-II weights: Table 3.1's 1.1 on the band-passed normal force, and
#: the same on the two band-passed tangential forces, since Pacinian units are
#: (if anything) more sensitive to vibration parallel to the skin (thesis §2.3,
#: l. 146) and the transients of lift-off and table contact are mostly
#: tangential. ``TABLE_3_1["FA_II"]`` restores the original (normal only).
FA_II_WEIGHTS = (1.1, 0.0, 1.1, 0.0, 1.1, 0.0)


class AfferentParamError(UserError, ValueError):
    """An afferent model parameter is invalid."""


#: Upper bound of every gain, weight and threshold. The kernel computes in float32
#: (largest value 3.4e38): gain x weight x intensity must stay far inside it, or a
#: class silently stops firing. The largest default, FA-II's gain, is 2.6e7.
PARAM_MAX = 1e10


def _finite_nonneg(name: str, value: Any, hi: float = PARAM_MAX) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise AfferentParamError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(v) or v < 0:
        raise AfferentParamError(f"{name}: expected a finite number >= 0, got {value!r}")
    if v > hi:
        raise AfferentParamError(f"{name}: expected at most {hi:g} (the model computes in "
                                 f"float32), got {v:g}")
    return v


@dataclass(frozen=True)
class ClassParams:
    """Parameters of one afferent class.

    weights:      six weights (Z, dZ, Y, dY, X, dX), Table 3.1 by default.
    gain:         imp/s per intensity unit above threshold.
    threshold:    intensity below which the unit is silent.
    max_rate_hz:  the rate is clipped at this value (saturation of the
                  rate-intensity function); ``None`` for the original linear
                  model (then at most one spike per bin, i.e. 1/dt). Must stay
                  below 1/dt.
    isi_cv:       spike-to-spike jitter of the integrator threshold (mean 1):
                  its coefficient of variation, which is the CV of the
                  inter-spike intervals under a steady stimulus.
    isi_model:    ``"gaussian"``: thresholds 1 + isi_cv·N(0, 1) (clipped at
                  0.05) → normally distributed intervals (FA-I, FA-II, SA-II);
                  ``"gamma"``: gamma-distributed thresholds, shape 1/isi_cv²;
                  with isi_cv = 1 they are exponential and the spike train is a
                  Poisson process (SA-I, thesis §3.2 l. 428-431).
    noise:        optional additive Gaussian noise on the intensity (standard
                  deviation in intensity units for white noise sampled at 1 ms,
                  scaled by sqrt(1 ms/dt) so it is independent of dt) — the
                  original Israelsson scheme; 0 by default (slower when on).
    refractory_s: absolute refractory period; 0 (off) reproduces the original.
    """

    weights: tuple[float, ...]
    gain: float
    threshold: float
    max_rate_hz: float | None = None
    isi_cv: float = 0.2
    isi_model: str = "gaussian"
    noise: float = 0.0
    refractory_s: float = 0.0

    def __post_init__(self) -> None:
        w = tuple(self.weights)
        if len(w) != 6:
            raise AfferentParamError(f"weights: expected 6 values {WEIGHT_TERMS}, got {len(w)}")
        w = tuple(_finite_nonneg(f"weights[{t}]", x) for t, x in zip(WEIGHT_TERMS, w, strict=True))
        object.__setattr__(self, "weights", w)
        object.__setattr__(self, "gain", _finite_nonneg("gain", self.gain))
        object.__setattr__(self, "threshold", _finite_nonneg("threshold", self.threshold))
        if self.max_rate_hz is not None:
            m = _finite_nonneg("max_rate_hz", self.max_rate_hz)
            if m <= 0:
                raise AfferentParamError("max_rate_hz: expected > 0 or None")
            object.__setattr__(self, "max_rate_hz", m)
        cv = _finite_nonneg("isi_cv", self.isi_cv)
        if not 0.01 <= cv <= 1.0:
            raise AfferentParamError(f"isi_cv: expected 0.01 <= cv <= 1.0, got {cv}")
        object.__setattr__(self, "isi_cv", cv)
        if self.isi_model not in ("gaussian", "gamma"):
            raise AfferentParamError(
                f"isi_model: expected 'gaussian' or 'gamma', got {self.isi_model!r}")
        object.__setattr__(self, "noise", _finite_nonneg("noise", self.noise))
        object.__setattr__(self, "refractory_s", _finite_nonneg("refractory_s", self.refractory_s))


def _default(name: str, **kw: Any) -> ClassParams:
    return ClassParams(weights=TABLE_3_1[name], **kw)


@dataclass(frozen=True)
class AfferentParams:
    """Parameters of all four classes plus the FA-II band-pass filter.

    Build variants with :meth:`with_class`, e.g.
    ``AfferentParams().with_class("FA_I", gain=100.0)``, or from a plain dict
    (a YAML/ROS parameter file) with :meth:`from_dict`.
    """

    fa_i: ClassParams = field(default_factory=lambda: _default(
        "FA_I", gain=200.0, threshold=0.3, max_rate_hz=300.0, isi_cv=0.25))
    sa_i: ClassParams = field(default_factory=lambda: _default(
        "SA_I", gain=150.0, threshold=0.12, max_rate_hz=300.0, isi_cv=1.0, isi_model="gamma"))
    #: FA-II threshold 2.4e-5 = 22 µN of band-passed digit force (weight 1.1), about
    #: 8 nm of pad deformation at a 3 N grip: Pacinian units are the most sensitive
    #: of the four (vibration thresholds well under 0.1 µm near 250-300 Hz; Johansson,
    #: Landström & Lundström 1982, Brain Res 244:17).  It sits between the quasi-static
    #: loading (≤ 1.4e-5: the band-pass's response to the force's curvature) and a
    #: lift-off (≈ 4.3e-5) of the scripted lift; the gain brings that lift-off to the
    #: 500 imp/s cap for a few ms (2-4 spikes per digit).  Per object: `dexgrip
    #: experiment liftoff` (docs/AFFERENTS.md).
    fa_ii: ClassParams = field(default_factory=lambda: ClassParams(
        weights=FA_II_WEIGHTS, gain=2.6e7, threshold=2.4e-5, max_rate_hz=500.0, isi_cv=0.2))
    sa_ii: ClassParams = field(default_factory=lambda: _default(
        "SA_II", gain=11.0, threshold=1.5, max_rate_hz=100.0, isi_cv=0.1))
    #: FA-II band-pass corner frequencies (Hz), thesis §3.2 l. 427.
    fa_ii_band_hz: tuple[float, float] = (245.0, 375.0)
    #: Butterworth order per band edge: 2 → 12 dB/octave skirts.
    fa_ii_order: int = 2
    #: FA-II field: the taxels whose normal force exceeds this (N); 0 → every taxel
    #: of the digit (the default: the thesis's whole-finger field).  A positive gate
    #: adds a step to the digit's total each time a taxel crosses it, which the
    #: band-pass turns into spurious transients; use it only with a noisy sensor.
    fa_ii_contact_n: float = 0.0
    #: How FA-II combines its weighted band-passed components: "vector" (the
    #: magnitude, sqrt of the sum of squares: a Pacinian unit responds to the
    #: vibration whatever its direction) or "sum" (the weighted sum of the
    #: rectified components, as for the other classes).
    fa_ii_combine: str = "vector"
    #: Window (s) of the force derivatives of FA-I, SA-I and SA-II: the
    #: difference over round(window/dt) samples (at least 1). 0 → one sample,
    #: as the original; the default keeps the taxel sensor noise (white, per
    #: 1 ms sample) from dominating the derivative terms.
    deriv_window_s: float = 0.010

    def __post_init__(self) -> None:
        for f in ("fa_i", "sa_i", "fa_ii", "sa_ii"):
            if not isinstance(getattr(self, f), ClassParams):
                raise AfferentParamError(f"{f}: expected ClassParams")
        lo, hi = (float(x) for x in self.fa_ii_band_hz)
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
            raise AfferentParamError(
                f"fa_ii_band_hz: expected 0 < low < high, got {self.fa_ii_band_hz}")
        object.__setattr__(self, "fa_ii_band_hz", (lo, hi))
        object.__setattr__(self, "fa_ii_contact_n",
                           _finite_nonneg("fa_ii_contact_n", self.fa_ii_contact_n))
        if self.fa_ii_combine not in ("vector", "sum"):
            raise AfferentParamError(
                f"fa_ii_combine: expected 'vector' or 'sum', got {self.fa_ii_combine!r}")
        w = _finite_nonneg("deriv_window_s", self.deriv_window_s)
        if w > 0.1:
            raise AfferentParamError(f"deriv_window_s: expected <= 0.1 s, got {w}")
        object.__setattr__(self, "deriv_window_s", w)
        if int(self.fa_ii_order) != self.fa_ii_order or not 1 <= self.fa_ii_order <= 4:
            raise AfferentParamError(f"fa_ii_order: expected 1..4, got {self.fa_ii_order}")

    def by_code(self, code: int) -> ClassParams:
        return {FA_I: self.fa_i, SA_I: self.sa_i, FA_II: self.fa_ii, SA_II: self.sa_ii}[code]

    def with_class(self, name: str, **changes: Any) -> AfferentParams:
        """A copy with some fields of one class (``"FA_I"``…) changed."""
        attr = _attr(name)
        return replace(self, **{attr: replace(getattr(self, attr), **changes)})

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for code, name in CLASS_NAMES.items():
            cp = self.by_code(code)
            out[name] = {f.name: (list(getattr(cp, f.name)) if f.name == "weights"
                                  else getattr(cp, f.name)) for f in fields(cp)}
        out["fa_ii_band_hz"] = list(self.fa_ii_band_hz)
        out["fa_ii_order"] = self.fa_ii_order
        out["deriv_window_s"] = self.deriv_window_s
        out["fa_ii_contact_n"] = self.fa_ii_contact_n
        out["fa_ii_combine"] = self.fa_ii_combine
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> AfferentParams:
        """Defaults overridden by ``{"FA_I": {"gain": ...}, ..., "fa_ii_band_hz": [..]}``."""
        if not isinstance(data, dict):
            raise AfferentParamError("afferent parameters: expected a mapping")
        p = cls()
        for key, value in data.items():
            if key in CLASS_CODES:
                if not isinstance(value, dict):
                    raise AfferentParamError(f"{key}: expected a mapping of class parameters")
                known = {f.name for f in fields(ClassParams)}
                bad = set(value) - known
                if bad:
                    raise AfferentParamError(f"{key}: unknown parameter(s) {sorted(bad)}")
                try:
                    p = p.with_class(key, **value)
                except TypeError as exc:
                    raise AfferentParamError(f"{key}: {exc}") from None
            elif key in ("fa_ii_band_hz", "fa_ii_order", "deriv_window_s", "fa_ii_contact_n",
                         "fa_ii_combine"):
                p = replace(p, **{key: tuple(value) if key == "fa_ii_band_hz" else value})
            else:
                raise AfferentParamError(f"unknown afferent parameter '{key}'")
        return p


def _attr(name: str) -> str:
    if name not in CLASS_CODES:
        raise AfferentParamError(f"unknown afferent class '{name}' (one of {list(CLASS_CODES)})")
    return name.lower()


@dataclass(frozen=True)
class AfferentLayout:
    """Where the units of one digit sit on its taxel grid.

    fa_i_per_taxel, sa_i_per_taxel: units per taxel with a 1-taxel field.
    sa_ii_stride: SA-II centres every ``stride`` taxels in rows and columns
        (centred on the grid); 0 for none. 3 mm ≈ 11 units/cm² (fingertip SA-II
        density ≈ 9/cm², Johansson & Vallbo 1979).
    sa_ii_radius2: SA-II field = taxels with dr² + dc² <= radius2; 5 gives the
        21-point field of the thesis (§3.2, l. 420).
    fa_ii_units: FA-II units with the whole grid as field (one per finger).
    """

    fa_i_per_taxel: int = 1
    sa_i_per_taxel: int = 1
    sa_ii_stride: int = 3
    sa_ii_radius2: int = 5
    fa_ii_units: int = 1

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or int(v) != v or v < 0:
                raise AfferentParamError(f"layout.{f.name}: expected an integer >= 0, got {v!r}")
            object.__setattr__(self, f.name, int(v))
