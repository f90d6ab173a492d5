"""Events of a recorded lift, detected from the simulated state (for scoring).

Contact is the first taxel contact, lift-off the moment the object leaves the
table (for at least 20 ms), a slip the interval in which at least 75 % of the
contact taxels of both digits slide, table contact the moment the object
touches the table again, release ends when the last taxel loses contact.

This reads simulator ground truth (table contact, slipping flags), so it scores
a lift after the fact; a controller detects its events from afferent and
estimator signals instead.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from dexgrip_ros.control.scripted import (
    T_HOLD,
    T_LOAD,
    T_LOAD_END,
    T_RELEASE,
    T_REPLACE,
    T_SLIP,
    T_SLIP_LEN,
)

if TYPE_CHECKING:
    from dexgrip_ros.sim.lift import LiftRecord


def _first(mask: np.ndarray, t: np.ndarray, after: float = -1.0) -> float | None:
    idx = np.flatnonzero(mask & (t >= after))
    return float(t[idx[0]]) if idx.size else None


def detect_events(rec: LiftRecord, slip_perturbation: bool) -> list[tuple[str, float, float]]:
    t = rec.t
    any_contact = rec.contact["thumb"].any(axis=(1, 2)) | rec.contact["finger"].any(axis=(1, 2))
    ev: list[tuple[str, float, float]] = []
    t_contact = _first(any_contact, t)
    if t_contact is not None:
        ev.append(("contact", t_contact, max(t_contact, T_LOAD)))
    # lift-off: the object leaves the table and stays off for 20 ms
    off = ~rec.table_contact
    k = max(1, int(round(0.02 / rec.dt)))
    stays_off = np.array([off[i:i + k].all() for i in range(off.size)]) if off.any() else off
    t_lift = _first(stays_off, t, after=T_LOAD)
    ev.append(("loading", T_LOAD, t_lift if t_lift is not None else T_LOAD_END))
    if t_lift is None:
        return ev
    ev.append(("liftoff", t_lift, max(t_lift, T_HOLD)))
    ev.append(("hold", T_HOLD, T_REPLACE))
    if slip_perturbation:
        sf = np.minimum(rec.slip_fraction["thumb"], rec.slip_fraction["finger"])
        win = (t >= T_SLIP) & (t < T_SLIP + T_SLIP_LEN + 0.1)
        idx = np.flatnonzero(win & (sf >= 0.75))
        if idx.size:
            ev.append(("slip", float(t[idx[0]]), float(t[idx[-1]])))
    t_table = _first(rec.table_contact, t, after=T_REPLACE)
    if t_table is not None:
        ev.append(("table_contact", t_table, max(t_table, T_RELEASE)))
    lost = _first(~any_contact, t, after=T_RELEASE)
    ev.append(("release", T_RELEASE, lost if lost is not None else float(t[-1])))
    ev.sort(key=lambda e: e[1])
    return ev
