# The sensitivity sweep of issue 12 item 4: each controller constant at 0.5x and 1.5x its
# PhaseParams default (k_ann and k_mec capped at 1), one condition each, plus the baseline.
conditions:
- {name: baseline}
sweep:
  constants: [k_ann, k_mec, slip_threshold, safety_margin, burst_gain, slip_gain, probe_gain,
              probe_follow]
  factors: [0.5, 1.5]
