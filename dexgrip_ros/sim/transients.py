"""The mechanical transient of a lift-off at the fingertip, in a 1-D check.

The world integrates the object-table contact as Bullet's rigid contact.  This
module answers whether a compliant contact would add a transient at lift-off that
the rigid one misses, and how the transient scales with the load-force rate.  It
integrates the vertical dynamics of the lift at a 10 us step:

- the object (mass ``m``) on the table, either rigid (a unilateral constraint) or
  compliant: Hertz with Hunt-Crossley damping, N = K d^{3/2} (1 + alpha d'),
  K = (4/3) E* sqrt(Rc) (Hunt & Crossley 1975; Johnson, *Contact Mechanics* 1985);
- the two digits lumped into one (forces x 2): a pad of mass ``m_pad`` driven by the
  load force LF(t) (force source, as the world's load actuators) with the actuator
  damping ``c`` to the hand, coupled to the object by the pad's tangential stiffness
  ``k_s`` (Hertz-Mindlin, 2 a G*) and damping ``c_s`` (the skin's);
- LF(t) held, then ramped at ``rate`` N/s per digit through lift-off (the ramp's
  start is itself a kink: keep ``rate`` below about 50 N/s so that lift-off comes
  at least 20 ms after it).

The digit's contact force is sampled at 1 kHz and band-passed in the FA-II band
(245-375 Hz, Butterworth order 2 per edge, as the afferent model); the result is its
peak around lift-off.  See docs/SIM.md, *Lift-off and impact transients*.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dexgrip_ros.core.constants import GRAVITY_MPS2
from dexgrip_ros.sim.skin import SkinConfig
from dexgrip_ros.sim.world import LOAD_DAMPING, PAD_LINK_MASS, Z_LINK_MASS

FA_II_BAND_HZ = (245.0, 375.0)


@dataclass
class LiftoffTransient:
    t_lift_s: float            # first instant without table force
    peak_n: float              # peak band-passed contact force per digit around lift-off
    hold_n: float              # the same, 0.1-0.2 s after lift-off (steady state)
    rate_n_s: float            # load-force rate per digit through lift-off


def band_pass(x: np.ndarray, fs: float = 1000.0, band=FA_II_BAND_HZ) -> np.ndarray:
    """The FA-II band-pass (Butterworth, order 2 per edge) along axis 0."""
    from scipy import signal

    sos = signal.butter(2, band, btype="bandpass", fs=fs, output="sos")
    return signal.sosfilt(sos, x, axis=0)


def liftoff_transient(rate_n_s: float = 2.9, table: str = "rigid", mass_kg: float = 0.2,
                      e_star_pa: float = 2e9, radius_m: float = 5e-3,
                      hc_alpha_s_m: float = 0.2, grip_n: float = 3.0,
                      skin: SkinConfig | None = None, dt: float = 1e-5) -> LiftoffTransient:
    """Integrate a lift-off (``table`` = 'rigid' or 'hertz') and band-pass the digit force."""
    if table not in ("rigid", "hertz"):
        raise ValueError(f"table must be 'rigid' or 'hertz', got {table!r}")
    cfg = (skin or SkinConfig()).validate()
    m, w = mass_kg, mass_kg * GRAVITY_MPS2
    m_pad = PAD_LINK_MASS + Z_LINK_MASS
    c = LOAD_DAMPING
    a = (3.0 * grip_n * cfg.radius_m / (4.0 * cfg.E_star)) ** (1.0 / 3.0)
    k_s = 2.0 * a * cfg.G_star
    c_s = cfg.tangential_damping_s * k_s
    K = 4.0 / 3.0 * e_star_pa * math.sqrt(radius_m)
    lf0 = max(0.0, w / 2.0 - 0.1 * rate_n_s)   # per digit, held until t_ramp: lift-off
    # comes 0.1 s into the ramp (sooner above 10 N/s), clear of the ramp's own start
    t_ramp = 0.05
    t_lift_est = t_ramp + (w / 2.0 - lf0) / rate_n_s
    t_end = t_lift_est + 0.25
    # start in equilibrium: table carries w - 2 lf0, the skin lf0
    z = 0.0 if table == "rigid" else -((w - 2.0 * lf0) / K) ** (2.0 / 3.0)
    v, zp, vp = 0.0, z + lf0 / k_s, 0.0
    n = int(round(t_end / dt))
    every = int(round(1e-3 / dt))
    f_rec = np.empty(n // every + 1)
    t_lift = None
    for i in range(n):
        t = i * dt
        lf = lf0 + rate_n_s * max(0.0, t - t_ramp)
        fs = k_s * (zp - z) + c_s * (vp - v)           # skin force on the object, per digit
        if table == "rigid":
            on = z <= 0.0 and v <= 0.0
            n_tab = max(0.0, w - 2.0 * fs) if on else 0.0
        else:
            d = -z
            n_tab = K * d ** 1.5 * max(0.0, 1.0 - hc_alpha_s_m * v) if d > 0.0 else 0.0
        if t_lift is None and n_tab == 0.0 and t > t_ramp:
            t_lift = t
        v += (2.0 * fs + n_tab - w) / m * dt
        z += v * dt
        if table == "rigid" and z < 0.0:
            z, v = 0.0, 0.0
        vp += (lf - fs - c * vp) / m_pad * dt
        zp += vp * dt
        if i % every == 0:
            f_rec[i // every] = fs
    bp = np.abs(band_pass(f_rec - f_rec[0]))
    k = int(round((t_lift if t_lift is not None else t_lift_est) / 1e-3))
    return LiftoffTransient(t_lift_s=float(t_lift) if t_lift is not None else float("nan"),
                            peak_n=float(bp[max(0, k - 15):k + 30].max()),
                            hold_n=float(bp[k + 100:k + 200].max()), rate_n_s=rate_n_s)
