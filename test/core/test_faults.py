"""Fault injection core (dexgrip_ros/faults.py): specs, files, and each fault applied."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from dexgrip_ros.core.sensing import TaxelBlock
from dexgrip_ros.errors import UserError
from dexgrip_ros.faults import (
    FaultSpec,
    SpikeChannel,
    TaxelFaults,
    dead_mask,
    load_faults,
    parse_silence,
    phase_fields,
    sweep_conditions,
)

CONFIG = Path(__file__).resolve().parents[2] / "config" / "faults"


def test_the_committed_fault_files_load():
    pf = load_faults(CONFIG / "partial_failure.yaml")
    names = [c.name for c in pf]
    assert names[0] == "baseline" and not pf[0].active
    by = {c.name: c for c in pf}
    assert by["dead_10pct+noise_x2"].dead_taxels == 0.1
    assert by["dead_10pct+noise_x2"].afferent_noise_scale == 2.0
    assert by["fa1_silenced"].silence == ("FA_I",)
    assert by["latency_20ms"].spike_latency_ticks == 2
    assert by["vision_missing"].percept_material == "unknown"
    assert by["stale_memory"].stale_memory.force_ratio_scale == 0.5
    sens = load_faults(CONFIG / "sensitivity.yaml")
    assert len(sens) == 1 + 5 * 2
    assert len(load_faults(CONFIG / "sensitivity_more.yaml")) == 1 + 4 * 2
    k = {c.name: c for c in sens}["k_ann x0.5"]
    assert dict(k.phase) == {"k_ann": 0.25} and k.phase_params().k_ann == 0.25
    assert {c.name: c for c in sens}["k_mec x1.5"].phase_params().k_mec == 1.0   # capped
    assert load_faults(CONFIG / "tiny.yaml")[1].describe() == "10% dead taxels, afferent noise x2"


@pytest.mark.parametrize("text, needle", [
    ("conditions: [{name: a, dead_taxels: 1.5}]", "dead_taxels must be a number in [0, 1]"),
    ("conditions: [{name: a, silence: [FA_III]}]", "silence must be a list"),
    ("conditions: [{name: a, percept_material: unobtainium}]", "unknown material"),
    ("conditions: [{name: a, colour: red}]", "unknown key(s) colour"),
    ("conditions: [{name: a, phase: {k_banana: 1}}]", "unknown controller constant 'k_banana'"),
    ("conditions: [{name: a, phase: {k_ann: 2.0}}]", "k_ann must be in [0, 1]"),
    ("conditions: [{name: a, phase: {load_time_s: 0.0}}]", "load_time_s must be > 0"),
    ("conditions: [{name: a, phase: {probe_ticks: 2.5}}]", "must be an integer"),
    ("conditions: [{name: a, spike_latency_ticks: -1}]", "spike_latency_ticks"),
    ("conditions: [{name: a, afferent_noise_scale: .nan}]", "afferent_noise_scale"),
    ("conditions: [{name: a}, {name: a}]", "repeated: a"),
    ("conditions: [{name: a, stale_memory: {force_ratio_scale: 0}}]", "force_ratio_scale"),
    ("sweep: {constants: [nope]}", "unknown controller constant 'nope'"),
    ("sweep: {constants: [[k_ann]]}", "unknown controller constant"),
    ("conditions: [{name: a, silence: [[FA_I]]}]", "silence must be a list"),
    ("conditions: [{name: a, percept_material: [wood]}]", "percept_material"),
    ("conditions: [{name: a, phase: [k_ann]}]", "phase"),
    ("conditions: [{name: [a]}]", "name"),
    ("conditions: 3", "'conditions' must be a list"),
    ("{a: [", "not YAML"),
    ("- 1", "needs a 'conditions' list"),
])
def test_bad_fault_files_are_one_line(tmp_path, text, needle):
    p = tmp_path / "f.yaml"
    p.write_text(text)
    with pytest.raises(UserError) as exc:
        load_faults(p)
    msg = str(exc.value)
    assert needle in msg and "\n" not in msg and len(msg) < 400, msg


def test_missing_and_binary_files_are_one_line(tmp_path):
    with pytest.raises(UserError, match="No such file"):
        load_faults(tmp_path / "none.yaml")
    p = tmp_path / "bin.yaml"
    p.write_bytes(b"\xff\xfe\x00conditions")
    with pytest.raises(UserError):
        load_faults(p)


def test_phase_fields_are_read_generically():
    from dataclasses import fields

    from dexgrip_ros.control.phase import PhaseParams
    kinds = phase_fields()
    assert {f.name for f in fields(PhaseParams)} >= set(kinds)
    assert kinds["k_ann"] is float and kinds["probe_ticks"] is int
    conds = sweep_conditions(["probe_ticks"], [0.5, 1.5])
    assert [dict(c.phase)["probe_ticks"] for c in conds] == [2, 6]


def test_dead_mask_is_seeded_sized_and_per_digit():
    a = dead_mask(5, 9, 0.1, 3, 0)
    assert a.shape == (5, 9) and a.sum() == round(0.1 * 45)
    assert np.array_equal(a, dead_mask(5, 9, 0.1, 3, 0))
    assert not np.array_equal(a, dead_mask(5, 9, 0.1, 3, 1))
    assert not np.array_equal(a, dead_mask(5, 9, 0.1, 4, 0))
    assert dead_mask(5, 9, 0.0, 3, 0).sum() == 0 and dead_mask(5, 9, 1.0, 3, 0).all()


def _block(digit="thumb", rows=5, cols=9, samples=10, seed=0):
    rng = np.random.default_rng(seed)
    n = rng.uniform(0.01, 0.1, (samples, rows, cols)).astype(np.float32)
    sx = rng.normal(0, 0.01, n.shape).astype(np.float32)
    sy = rng.normal(0, 0.01, n.shape).astype(np.float32)
    return TaxelBlock(digit, 0, 0.0, 1e-3, 1e-3, n, sx, sy)


def test_dead_taxels_read_zero_and_the_others_are_untouched():
    b = _block()
    f = TaxelFaults(0.3, seed=7)
    out = f.apply(b)
    m = f.mask("thumb", 5, 9)
    assert m.sum() == round(0.3 * 45)
    for name in ("normal_n", "shear_x_n", "shear_y_n"):
        a = getattr(out, name)
        assert np.all(a[:, m] == 0.0), name
        assert np.array_equal(a[:, ~m], getattr(b, name)[:, ~m]), name
    assert np.all(b.normal_n[:, m] > 0), "the input block is not changed in place"
    assert TaxelFaults(0.0).apply(b) is b


def test_readers_repair_dead_taxels_from_their_live_neighbours():
    from dexgrip_ros.core.sensing import repair_dead_taxels

    # a smooth pressure field (a plane), so a neighbour mean is close to the truth
    r, c = np.meshgrid(np.arange(5), np.arange(9), indexing="ij")
    field = (0.05 + 0.01 * r + 0.005 * c).astype(np.float32)
    rng = np.random.default_rng(1)
    n = (field[None] + rng.normal(0, 2e-4, (10, 5, 9))).astype(np.float32)
    sx, sy = (0.3 * n).astype(np.float32), (0.1 * n).astype(np.float32)
    b = TaxelBlock("thumb", 0, 0.0, 1e-3, 1e-3, n, sx, sy)
    assert repair_dead_taxels(b) is b, "a healthy pad is untouched (the same block)"
    f = TaxelFaults(0.1, seed=3)
    m = f.mask("thumb", 5, 9)
    fixed = repair_dead_taxels(f.apply(b))
    for name, scale in (("normal_n", 1.0), ("shear_x_n", 0.3), ("shear_y_n", 0.1)):
        a = getattr(fixed, name)
        assert np.array_equal(a[:, ~m], getattr(b, name)[:, ~m]), name
        assert np.all(np.abs(a[:, m] - scale * field[m]) < scale * 0.01), name
    # a noise-free pad (half of it or more exactly 0: out of contact) is left alone
    z = np.zeros((10, 5, 9), np.float32)
    z[:, 2, 2:5] = 1.0
    q = TaxelBlock("thumb", 0, 0.0, 1e-3, 1e-3, z, z.copy(), z.copy())
    assert repair_dead_taxels(q) is q


def _pop(seed=0):
    from dexgrip_ros.afferents.model import AfferentPopulation

    return AfferentPopulation(5, 9, pitch_m=1e-3, dt=1e-3, seed=seed)


def _press(T=10, k=0):
    """A block of a pressing, sliding contact (FA-I and SA-I fire)."""
    t = (np.arange(T) + k * T) * 1e-3
    amp = 0.2 * (1 + np.sin(2 * np.pi * 8 * t))[:, None, None]
    n = np.broadcast_to(amp, (T, 5, 9)).astype(np.float32).copy()
    sx = 0.3 * n
    return n, sx, np.zeros_like(n), float(k * T * 1e-3)


def _run(channel, ticks=12, seed=0):
    pop = _pop(seed)
    out = []
    for k in range(ticks):
        n, sx, sy, t0 = _press(k=k)
        out.append(channel.encode(pop, n, sx, sy, t0=t0) if channel else
                   pop.process(n, sx, sy, t0=t0))
    return pop, out


def test_an_intact_channel_is_the_population_itself():
    _, plain = _run(None)
    _, same = _run(SpikeChannel())
    assert sum(len(b) for b in plain) > 50
    for a, b in zip(plain, same, strict=True):
        assert np.array_equal(a.unit_index, b.unit_index) and np.array_equal(a.bin_index,
                                                                             b.bin_index)


def test_silenced_fa1_fires_nothing_and_the_other_classes_are_unchanged():
    pop, plain = _run(None)
    _, quiet = _run(SpikeChannel(silence=("FA_I",)))
    cls = pop.unit_class
    assert sum(int(np.sum(cls[b.unit_index] == 0)) for b in plain) > 10, "FA-I fires unsilenced"
    for a, b in zip(plain, quiet, strict=True):
        assert not np.any(cls[b.unit_index] == 0)
        keep = cls[a.unit_index] != 0
        assert np.array_equal(a.unit_index[keep], b.unit_index)
    assert parse_silence("FA_I, SA_II") == ("FA_I", "SA_II")
    with pytest.raises(UserError):
        parse_silence("FA_I,XX")


def test_latency_gives_tick_k_the_spikes_of_tick_k_minus_n_restamped():
    _, plain = _run(None)
    _, late = _run(SpikeChannel(latency_ticks=2))
    assert len(late[0]) == len(late[1]) == 0
    for k in range(2, len(plain)):
        assert np.array_equal(late[k].unit_index, plain[k - 2].unit_index)
        assert np.array_equal(late[k].bin_index, plain[k - 2].bin_index)
        assert late[k].t0 == plain[k].t0 and late[k].n_bins == plain[k].n_bins


def test_scaled_noise_adds_the_missing_variance_seeded():
    ch = SpikeChannel(noise_scale=2.0, sensor_noise_n=2e-4)
    assert math.isclose(ch.extra_sd, 2e-4 * math.sqrt(3))
    assert SpikeChannel(noise_scale=1.0, sensor_noise_n=2e-4).extra_sd == 0.0

    class Rec:
        unit_class = np.zeros(0)
        negative_tolerance_n = 5e-3

        def process(self, n, sx, sy, t0=None):
            self.got = (n, sx, sy)
            from dexgrip_ros.afferents.model import SpikeBlock
            e = np.zeros(0, np.int32)
            return SpikeBlock(e, e, len(n), 0, t0 or 0.0, 1e-3)

    zero = np.zeros((2000, 5, 9), np.float32)
    rec = Rec()
    ch.encode(rec, zero, zero, zero, t0=0.0)
    for a in rec.got:
        assert abs(float(np.std(a)) - ch.extra_sd) < 0.02 * ch.extra_sd
    rec2 = Rec()
    SpikeChannel(noise_scale=2.0, sensor_noise_n=2e-4).encode(rec2, zero, zero, zero, t0=0.0)
    assert np.array_equal(rec.got[0], rec2.got[0]), "seeded"
    _, plain = _run(None)
    _, noisy = _run(SpikeChannel(noise_scale=20.0, sensor_noise_n=2e-4))
    assert any(not np.array_equal(a.unit_index, b.unit_index) for a, b in zip(plain, noisy,
                                                                             strict=True))


def test_percept_fault_renames_a_named_material_only():
    from dexgrip_ros.core.sensing import ObjectPercept

    p = ObjectPercept("box", "wood", (0.05, 0.04, 0.08), 0.0, (0.0, 0.0, 0.04))
    f = FaultSpec(percept_material="sandpaper")
    assert f.percept(p).material == "sandpaper"
    assert f.percept(replace(p, material="unknown")).material == "unknown"
    assert FaultSpec().percept(p) is p


def test_stale_memory_seeds_every_catalogue_material(tmp_path):
    from dexgrip_ros.core.materials import load_materials
    from dexgrip_ros.faults import StaleMemory
    from dexgrip_ros.memory import MemoryStore

    mats = load_materials()
    f = FaultSpec(stale_memory=StaleMemory(0.5, 0.5, 3))
    with MemoryStore(tmp_path / "m.sqlite3") as store:
        assert f.seed_memory(store) == len(mats)
        rec = store.lookup("wood")
    w = mats["wood"]
    assert rec.lift_count == 3
    assert math.isclose(rec.force_ratio, 0.5 / w.mu_static, rel_tol=1e-6)
    assert math.isclose(rec.density_kg_m3, 0.5 * w.density_kg_m3, rel_tol=1e-6)


def test_node_params_carry_every_fault():
    f = load_faults(CONFIG / "partial_failure.yaml")
    by = {c.name: c.node_params(2e-4) for c in f}
    assert by["dead_30pct"]["sim_node"]["fault.dead_taxels"] == 0.3
    assert by["fa1_silenced"]["afferent_node"]["fault.silence"] == "FA_I"
    assert by["latency_20ms"]["afferent_node"]["fault.spike_latency_ticks"] == 2
    assert by["noise_x2"]["afferent_node"]["fault.noise_scale"] == 2.0
    assert by["vision_wrong"]["sim_node"]["fault.percept_material"] == "sandpaper"
    s = {c.name: c for c in load_faults(CONFIG / "sensitivity.yaml")}
    # x 1.5 of the controller's own default (its value is PhaseParams', not this test's)
    from dexgrip_ros.control.phase import PhaseParams

    assert s["slip_threshold x1.5"].node_params(2e-4)["controller_node"] == {
        "phase.slip_threshold": pytest.approx(1.5 * PhaseParams().slip_threshold)}
