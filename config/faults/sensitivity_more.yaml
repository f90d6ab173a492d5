# More of the sweep (docs/ROBUSTNESS.md): the slip correction's gain and the grip probe's
# constants at 0.5x and 1.5x their PhaseParams defaults, plus the baseline.
conditions:
- {name: baseline}
sweep:
  constants: [slip_gain, probe_gain, probe_follow, probe_ticks]
  factors: [0.5, 1.5]
