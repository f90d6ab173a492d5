"""Every lift controller by name: what the controller node, ``dexgrip lift`` and the suite pick.

``make_controller(name, truth=None)``: ``phase`` (our controller, ``control/phase.py``),
``fixed_high``, ``fixed_low`` and ``oracle`` (``control/baselines.py``). ``truth`` is
what a baseline is told: the fixed grips use its mass (their load schedule), the
oracle its mass and friction; our controller is never told anything.
"""

from __future__ import annotations

from dexgrip_ros.control.baselines import Oracle, Truth, fixed_high, fixed_low
from dexgrip_ros.errors import UserError

#: Our controller first, then the baselines.
CONTROLLERS = ("phase", "fixed_high", "fixed_low", "oracle")
BASELINES = CONTROLLERS[1:]


def make_controller(name: str, truth: Truth | None = None, phase_params=None):
    """A fresh controller called ``name``; UserError for an unknown name or a truthless oracle.

    ``phase_params``: the phase controller's constants (PhaseParams; default its own).
    """
    if name == "phase":
        from dexgrip_ros.control.phase import PhaseController

        return PhaseController(phase_params)
    if name == "fixed_high":
        return fixed_high(truth.mass_kg if truth else None)
    if name == "fixed_low":
        return fixed_low(truth.mass_kg if truth else None)
    if name == "oracle":
        if truth is None:
            raise UserError("the oracle baseline needs the object's true mass and mu "
                            "(baseline.mass_kg, baseline.mu_static, baseline.mu_dynamic)")
        return Oracle(truth)
    raise UserError(f"unknown controller '{name}' (known: {', '.join(CONTROLLERS)})")
