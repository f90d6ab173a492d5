"""Every lift controller by name: what the controller node, ``dexgrip lift`` and the suite pick.

``make_controller(name, truth=None)``: ``phase`` (our controller, ``control/phase.py``),
``fixed_high``, ``fixed_low`` and ``oracle`` (``control/baselines.py``; the oracle needs
the :class:`~dexgrip_ros.control.baselines.Truth` it is told).
"""

from __future__ import annotations

from dexgrip_ros.control.baselines import Truth, fixed_high, fixed_low, Oracle
from dexgrip_ros.errors import UserError

#: Our controller first, then the baselines.
CONTROLLERS = ("phase", "fixed_high", "fixed_low", "oracle")
BASELINES = CONTROLLERS[1:]


def make_controller(name: str, truth: Truth | None = None):
    """A fresh controller called ``name``; UserError for an unknown name or a truthless oracle."""
    if name == "phase":
        from dexgrip_ros.control.phase import PhaseController

        return PhaseController()
    if name == "fixed_high":
        return fixed_high()
    if name == "fixed_low":
        return fixed_low()
    if name == "oracle":
        if truth is None:
            raise UserError("the oracle baseline needs the object's true mass and mu "
                            "(oracle.mass_kg, oracle.mu_static, oracle.mu_dynamic)")
        return Oracle(truth)
    raise UserError(f"unknown controller '{name}' (known: {', '.join(CONTROLLERS)})")
