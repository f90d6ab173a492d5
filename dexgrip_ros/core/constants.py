"""Names and physical constants every part of dexgrip shares (no ROS, no PyBullet)."""

from __future__ import annotations

#: The two digits of the hand, in the order every per-digit array uses: the thumb
#: touches the object's -y grip face, the finger its +y face.
DIGITS: tuple[str, str] = ("thumb", "finger")

#: Gravity (m/s^2): standard gravity 9.80665 rounded to 9.81, the value every
#: simulator validation and figure was computed with; the world's gravity and
#: every weight (mass x GRAVITY_MPS2) use it.
GRAVITY_MPS2 = 9.81
