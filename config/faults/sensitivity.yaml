# The sensitivity sweep of issue 12 item 4: each controller constant at 0.5x and 1.5x its
# PhaseParams default (k_ann and k_mec capped at 1), one condition each, plus the baseline.
# The slip correction's and the grip probe's constants: sensitivity_more.yaml.
conditions:
- {name: baseline}
sweep:
  constants: [k_ann, k_mec, slip_threshold, safety_margin, burst_gain]
  factors: [0.5, 1.5]
