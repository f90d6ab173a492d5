# The partial-failure study of issue 12 item 4: `dexgrip suite --faults` runs the suite
# once per condition (keys: dexgrip_ros/faults.py). The done-when: with 10 % dead taxels
# and doubled afferent noise the controller lifts >= 95 % of the standard suite, no drop.
conditions:
- {name: baseline}
- {name: dead_10pct, dead_taxels: 0.1}
- {name: dead_30pct, dead_taxels: 0.3}
- {name: fa1_silenced, silence: [FA_I]}
- {name: noise_x2, afferent_noise_scale: 2.0}
- {name: dead_10pct+noise_x2, dead_taxels: 0.1, afferent_noise_scale: 2.0}
- {name: vision_wrong, percept_material: sandpaper}   # the grippiest name: too little grip
- {name: vision_missing, percept_material: unknown}
- {name: latency_20ms, spike_latency_ticks: 2}         # 2 ticks of 10 ms (lockstep)
- name: stale_memory            # remembers every material as twice as grippy, half as dense
  stale_memory: {force_ratio_scale: 0.5, density_scale: 0.5, lift_count: 5}
