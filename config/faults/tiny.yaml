# A small faults file for tests and a quick look: the intact hand and the done-when pair.
conditions:
- {name: baseline}
- {name: dead_10pct+noise_x2, dead_taxels: 0.1, afferent_noise_scale: 2.0}
