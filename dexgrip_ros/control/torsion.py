"""Torque loads (thesis §2.11, §4.3): the torsion each fingertip carries, and the grip it needs.

Pure code, no ROS, no simulator. It reads only the fingertip wrenches (as a fingertip
force/torque sensor gives them) and the hand's own fingertip (pad radius and skin
moduli), never the object.

**The torsion a contact carries.** The wrench's moment about the pad's centre is
tau = r x F + M n, r the contact point (on the pad's sphere, ``|r| = R``), F the contact
force and M the torsional moment about the contact normal n = r / R. r x F is
perpendicular to r, so ``M = tau . r / R`` exactly, whatever the tangential forces.
r faces the object (``r_y = -sign(F_y) sqrt(R^2 - r_z^2)``), its height ``r_z`` from the
moment's other component (:func:`dexgrip_ros.control.slide.contact_height_m`; the
contact's position along the faces, r_x, is taken as 0: the face is flat and the grip
axis horizontal).

**What holds it.** A Hertzian contact's full-slip torsional moment is Lubkin's
(3 pi / 16) mu P a, a = (alpha P)^(1/3) the contact radius, alpha = 3 R / (4 E*): the
thesis's eq. 4.2, tau_f = 0.59 mu_s alpha^(1/3) f_n^(4/3) = beta_s f_n^(4/3)
(Jameson 1985). So a torsion M needs at least the normal force
P_t = (M / (0.59 mu alpha^(1/3)))^(3/4), growing faster than linearly with the torque
(Kinoshita et al. 1997: people's grip rises with the torque load, with a slope set by
the friction). A contact carrying both a tangential force Q and a torsion M slips
earlier than under either alone (the limit surface, Howe & Cutkosky 1996); here it is
taken as the ellipse (Q / mu P)^2 + (M / M_max(P))^2 = 1, so the grip needed for both is
the P that solves (P_q / P)^2 + (P_t / P)^(8/3) = 1, P_q the linear requirement: P_q when
there is no torque, P_t when there is no load, above both otherwise
(:func:`combined_grip_n`).

The simulator's own contact has the same moment law (``sim/kernels._torsion``), with
the linear and torsional limits independent of each other: the ellipse is the
conservative side of it, as it is of a real fingertip's.
"""

from __future__ import annotations

import math
from typing import Any

from dexgrip_ros.control.slide import PAD_RADIUS_M, contact_height_m

#: The fingertip's skin (Pa): Young's modulus and Poisson ratio of the simulated pad
#: (docs/SIM.md, ``SkinConfig.E``, ``SkinConfig.nu``), the hand's own property.
PAD_E_PA = 0.18e6
PAD_NU = 0.48
#: Lubkin's full-slip moment coefficient 3 pi / 16 (thesis eq. 4.2's 0.59).
LUBKIN = 3.0 * math.pi / 16.0


def pad_alpha_m3_per_n(radius_m: float = PAD_RADIUS_M, e_pa: float = PAD_E_PA,
                       nu: float = PAD_NU) -> float:
    """Hertz's alpha = 3 R / (4 E*) (m^3/N): the contact radius is (alpha P)^(1/3)."""
    return 3.0 * radius_m / (4.0 * e_pa / (1.0 - nu * nu))


#: alpha of the hand's pad (thesis eq. 4.2)
PAD_ALPHA_M3_PER_N = pad_alpha_m3_per_n()


def contact_torsion_nm(force: Any, torque: Any, radius_m: float = PAD_RADIUS_M,
                       min_normal_n: float = 0.5) -> float:
    """The torsional moment about the contact normal (N m, >= 0) from a fingertip wrench.

    0 when the contact cannot be read (normal force below ``min_normal_n``, a wrench not
    finite, the contact off the pad's sphere): no contact carries no torsion.
    """
    rz = contact_height_m(force, torque, radius_m, min_normal_n)
    if rz is None:
        return 0.0
    ty, tz = float(torque[1]), float(torque[2])
    if not (math.isfinite(ty) and math.isfinite(tz)):
        return 0.0
    ry = -math.copysign(math.sqrt(max(radius_m * radius_m - rz * rz, 0.0)), float(force[1]))
    return abs(ty * ry + tz * rz) / radius_m


def torsion_grip_n(torsion_nm: float, mu: float,
                   alpha_m3_per_n: float = PAD_ALPHA_M3_PER_N) -> float:
    """The normal force whose full-slip torsional moment is ``torsion_nm`` (N).

    (M / (0.59 mu alpha^(1/3)))^(3/4), thesis eq. 4.2 solved for f_n; 0 for no torsion.
    """
    if not torsion_nm > 0.0:
        return 0.0
    return (torsion_nm / (LUBKIN * mu * alpha_m3_per_n ** (1.0 / 3.0))) ** 0.75


def combined_grip_n(linear_n: float, torsion_n: float) -> float:
    """The smallest P with (linear_n / P)^2 + (torsion_n / P)^(8/3) <= 1 (N).

    ``linear_n``: the grip the tangential load needs alone; ``torsion_n``: the grip the
    torsion needs alone (:func:`torsion_grip_n`). Exactly ``linear_n`` without torsion
    and ``torsion_n`` without load; between max(both) and 2^(1/2) x max(both)
    otherwise (bisection to a relative 1e-9).
    """
    q, t = max(linear_n, 0.0), max(torsion_n, 0.0)
    if t <= 0.0:
        return q
    if q <= 0.0:
        return t
    lo = max(q, t)
    hi = lo * math.sqrt(2.0)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if (q / mid) ** 2 + (t / mid) ** (8.0 / 3.0) > 1.0:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-9 * hi:
            break
    return hi
