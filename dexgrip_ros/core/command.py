"""The hand's command: what a controller asks of the gripper each control tick.

Shared by the simulator (which applies it), the controllers (which compute it)
and the nodes (which carry it as ``dexgrip_interfaces/GripCommand``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dexgrip_ros.errors import UserError, finite_number

#: Largest grip or load force a digit's actuator exerts (N). Of the order of an
#: adult's tip-pinch strength (Mathiowetz et al. 1985 norms: 50-80 N), so the hand
#: is human-strong, and a controller cannot hide a bad friction estimate behind an
#: industrial squeeze.
MAX_FORCE_N = 50.0
#: Largest commanded arm speed per axis (m/s): the order of human reaching speeds
#: (peaks of 0.5-1 m/s); the scripted lift moves at 0.1 m/s.
MAX_SPEED_MPS = 0.5


@dataclass
class GripCommand:
    """One control tick of the hand.

    ``grip_force_n``: grip force of both digits along the grip axis (N, >= 0; 0 opens
    the hand); ``load_force_*_n``: vertical load force of each digit (N, + up);
    ``arm_velocity_mps``: arm velocity (m/s, world frame).
    """

    grip_force_n: float = 0.0
    load_force_thumb_n: float = 0.0
    load_force_finger_n: float = 0.0
    arm_velocity_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def validate(self) -> GripCommand:
        """Check the command; raise :class:`UserError` with a one-line reason."""
        try:
            gf = float(self.grip_force_n)
            lt = float(self.load_force_thumb_n)
            lo = float(self.load_force_finger_n)
            vx, vy, vz = (float(x) for x in self.arm_velocity_mps)
        except (TypeError, ValueError):
            self._explain()
            raise
        if not (0.0 <= gf <= MAX_FORCE_N and -MAX_FORCE_N <= lt <= MAX_FORCE_N
                and -MAX_FORCE_N <= lo <= MAX_FORCE_N
                and abs(vx) <= MAX_SPEED_MPS and abs(vy) <= MAX_SPEED_MPS
                and abs(vz) <= MAX_SPEED_MPS):
            self._explain()   # NaN fails every comparison and ends up here too
        return self

    def _explain(self) -> None:
        vals = {"grip_force_n": self.grip_force_n,
                "load_force_thumb_n": self.load_force_thumb_n,
                "load_force_finger_n": self.load_force_finger_n}
        for name, v in vals.items():
            f = finite_number(v, f"GripCommand.{name}")
            if abs(f) > MAX_FORCE_N:
                raise UserError(f"GripCommand.{name}={f:g} N exceeds +-{MAX_FORCE_N:g} N")
        if float(self.grip_force_n) < 0.0:
            raise UserError(f"GripCommand.grip_force_n must be >= 0, got {self.grip_force_n!r}")
        v = self.arm_velocity_mps
        try:
            vv = [float(x) for x in v]
        except (TypeError, ValueError):
            raise UserError(f"GripCommand.arm_velocity_mps must be 3 numbers, got {v!r}") from None
        if len(vv) != 3 or not all(math.isfinite(x) for x in vv):
            raise UserError(f"GripCommand.arm_velocity_mps must be 3 finite numbers, got {v!r}")
        if max(abs(x) for x in vv) > MAX_SPEED_MPS:
            raise UserError(f"GripCommand.arm_velocity_mps {tuple(vv)} exceeds "
                            f"{MAX_SPEED_MPS:g} m/s")
        raise UserError(f"GripCommand invalid: {self!r}")
