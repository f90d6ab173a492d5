"""What the toy plants of the controller's tests share: a digit's four afferent units, its
spike blocks (silent, touching) and a fingertip wrench in the simulator's convention.

The simulator's thumb touches the object's -y face and its finger the +y face, so the
object pushes the thumb towards -y and the finger towards +y; the contact point sits on the
pad's sphere facing the object (r from the pad's centre), the moment is r x F.
"""

from __future__ import annotations

import math

import numpy as np

from dexgrip_ros.control.slide import PAD_RADIUS_M
from dexgrip_ros.core.sensing import FA_I, SA_I, ObjectPercept, SpikeBlock, UnitTable, Wrench

UNITS = UnitTable(np.array([0, 1, 2, 3], np.uint8), np.zeros(4), np.zeros(4))
NO_SPIKES = SpikeBlock(np.zeros(0, np.int64), np.zeros(0, np.int64), 10, 4, 0.0, 1e-3)
#: a touching pad's FA-I and SA-I units fire in every 1 ms bin: the contact response the
#: controller's afferent check looks for (control/afferent_check.py)
TOUCH_SPIKES = SpikeBlock(np.tile(np.array([FA_I, SA_I], np.int64), 10),
                          np.repeat(np.arange(10, dtype=np.int64), 2), 10, 4, 0.0, 1e-3)
PERCEPT = ObjectPercept("box", "plastic", (0.05, 0.04, 0.08), 0.0, (0.0, 0.0, 0.04))


def pad_wrench(digit: str, grip_n: float, load_n: float, z_m: float = 0.0,
               torsion_nm: float = 0.0) -> Wrench:
    """The object's force on ``digit``'s pad (grip along y, ``load_n`` down) at height
    ``z_m`` on the pad, with ``torsion_nm`` about the contact normal."""
    side = 1.0 if digit == "thumb" else -1.0
    r = np.array([0.0, side * math.sqrt(PAD_RADIUS_M ** 2 - z_m * z_m), z_m])
    f = np.array([0.0, -side * grip_n, -load_n])
    return Wrench(f, np.cross(r, f) + torsion_nm * r / PAD_RADIUS_M)
