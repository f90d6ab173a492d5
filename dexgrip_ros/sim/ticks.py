"""One control tick of the world: its physics steps, and the tick's sensing as core types.

The one implementation of "StepResults -> TaxelBlock per digit" that sim_node publishes
and the in-process closed loop (``control/closedloop.py``) feeds to its afferents: a
tick is ``samples_per_tick`` steps with one held command; its taxel block per digit
holds every step's taxel forces as the skin produced them (the skin's seeded sensor
noise, ``SkinConfig.noise_n``, is already in them), stamped with the first step's time.
"""

from __future__ import annotations

import numpy as np

from dexgrip_ros.core.command import GripCommand
from dexgrip_ros.core.constants import DIGITS
from dexgrip_ros.core.sensing import TaxelBlock
from dexgrip_ros.core.truth import TaxelTruth
from dexgrip_ros.sim.kernels import S_FN, S_FTX, S_FTY, S_SLIP
from dexgrip_ros.sim.world import N_SKIN_SUMS, V_SKIN, GripperWorld, StepResult


class TickSamples:
    """The steps of one tick, copied from the world's packed step results.

    Buffers allocated once: forces (sample, normal/shear x/shear y, digit, taxel),
    flags (sample, contact/slipping, digit, taxel), the skin's totals (sample, digit,
    V_SKIN columns). :meth:`run` fills them; :meth:`taxel_blocks` and
    :meth:`taxel_truth` cut them per digit.
    """

    def __init__(self, world: GripperWorld, samples_per_tick: int) -> None:
        cfg = world.skin_cfg
        self.world = world
        self.n = int(samples_per_tick)
        self.grid = (cfg.rows, cfg.cols)
        ntax = cfg.rows * cfg.cols
        self.forces = np.zeros((self.n, 3, len(DIGITS), ntax), np.float32)
        self.flags = np.zeros((self.n, 2, len(DIGITS), ntax), bool)
        self.sums = np.zeros((self.n, len(DIGITS), N_SKIN_SUMS))
        self.first = 0.0
        self.state: StepResult | None = None

    def run(self, command: GripCommand) -> StepResult:
        """Step the world ``samples_per_tick`` times with ``command``; the last state.

        The command is checked once, before the first step (UserError: nothing ran).
        """
        world = self.world
        command.validate()
        self.first = world.t + world.dt
        skin = slice(V_SKIN, V_SKIN + len(DIGITS) * N_SKIN_SUMS)
        sums = self.sums.reshape(self.n, -1)
        state = None
        for i in range(self.n):
            state = world.step(command, validated=True)
            self.forces[i] = state.taxel_forces
            self.flags[i] = state.taxel_flags
            sums[i] = state.values[skin]
        self.state = state
        return state

    def taxel_blocks(self, tick: int) -> dict[str, TaxelBlock]:
        """Per digit the tick's taxel forces, as sim_node publishes them."""
        cfg, dt = self.world.skin_cfg, self.world.dt
        shape = (self.n, *self.grid)
        out = {}
        for j, d in enumerate(DIGITS):
            f = self.forces[:, :, j]
            out[d] = TaxelBlock(digit=d, tick=tick, stamp=self.first, pitch_m=cfg.pitch_m,
                                sample_period_s=dt, normal_n=f[:, 0].reshape(shape),
                                shear_x_n=f[:, 1].reshape(shape),
                                shear_y_n=f[:, 2].reshape(shape))
        return out

    def taxel_truth(self, tick: int, digit: str) -> TaxelTruth:
        """The digit's ground truth of the tick (scoring, datasets only)."""
        j = DIGITS.index(digit)
        shape = (self.n, *self.grid)
        g, sums = self.flags[:, :, j], self.sums[:, j]
        return TaxelTruth(digit=digit, tick=tick, stamp=self.first,
                          sample_period_s=self.world.dt, contact=g[:, 0].reshape(shape),
                          slipping=g[:, 1].reshape(shape), slip_share=sums[:, S_SLIP],
                          normal_n=sums[:, S_FN], tangential_n=sums[:, S_FTX:S_FTY + 1])
