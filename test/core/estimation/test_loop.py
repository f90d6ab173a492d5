"""Slip, in-loop protocol: committed model, features blind to the truth, streaming, scoring."""

import argparse

import numpy as np
import pytest

from dexgrip_ros.afferents.model import AfferentPopulation
from dexgrip_ros.core.sensing import TaxelBlock, UnitTable
from dexgrip_ros.errors import UserError
from dexgrip_ros.estimation import loop
from dexgrip_ros.estimation import loopdata as LD
from dexgrip_ros.estimation.cli import register_commands
from dexgrip_ros.estimation.models import ModelFileError
from dexgrip_ros.estimation.pipeline import model_paths

#: a short lift with a partial grip drop at 1.05 s (script clock), simulated once
K_TRIAL = 3


@pytest.fixture(scope="module")
def short():
    params = LD.default_params()
    params.update(duration_s=1.3, drop_start_s=[1.0, 1.05], drop_p=[0.0, 1.0, 0.0])
    cond = LD.trial_conditions(params, K_TRIAL)
    sim = LD.simulate(cond, params["duration_s"], params["sensor_noise_n"])
    return params, cond, sim


def _trial(monkeypatch, params, sim, flags=None):
    forces, fl, ts, dt, cfg = sim
    monkeypatch.setattr(LD, "simulate", lambda *a, **k: (forces, fl if flags is None else flags,
                                                         ts, dt, cfg))
    return LD.loop_trial(params, K_TRIAL)


def test_committed_loop_model_reproduces_its_committed_metrics():
    res = loop.check_committed()
    for split in ("trial", "pattern"):
        got, want = res[split], res[split]["committed"]
        for k in ("mae", "mse", "r", "slope", "intercept", "n", "onsets", "onsets_detected",
                  "onset_latency_ms_median", "false_alarms", "false_alarms_per_10s"):
            if want[k] is None:          # nothing to measure (pattern split: onsets)
                assert got[k] is None, (split, k)
            else:
                assert got[k] == pytest.approx(want[k], rel=1e-9, abs=1e-12), (split, k)


def test_features_do_not_see_the_slip_flags(monkeypatch, short):
    params, _cond, sim = short
    a = _trial(monkeypatch, params, sim)
    flags = sim[1].copy()
    flags[:, 1] = False                       # no taxel ever slips
    b = _trial(monkeypatch, params, sim, flags)
    assert a["y"].max() > 0.3                 # the drop makes the digit slip ...
    assert np.array_equal(a["X"], b["X"])     # ... and the inputs do not know it
    assert b["y"].max() == 0.0
    assert np.array_equal(a["tick"], b["tick"])


def test_the_drop_shows_in_the_fa_i_counts(monkeypatch, short):
    params, _cond, sim = short
    a = _trial(monkeypatch, params, sim)
    fa_i = np.expm1(a["X"][:, 12:15]).sum(axis=1)     # newest 10 ms, FA-I, every region
    slipping = a["y"] >= 0.3
    assert fa_i[slipping].mean() > 20 * max(fa_i[a["hold"]].mean(), 0.5)


@pytest.mark.parametrize("block_bins", [1, 5, 10, 30])
def test_estimator_streams_the_dataset_inputs(monkeypatch, short, block_bins):
    params, cond, sim = short
    a = _trial(monkeypatch, params, sim)
    forces, _fl, _ts, dt, cfg = sim
    model, meta = loop.load_model(model_paths("slip", "loop")["trial"])
    expect = model.predict(a["X"])
    j = 1                                              # the finger
    shape = (forces.shape[0], cfg.rows, cfg.cols)
    fz, fx, fy = (forces[:, c, j].reshape(shape) for c in range(3))
    pop = AfferentPopulation(cfg.rows, cfg.cols, pitch_m=cfg.pitch_m, dt=dt,
                             seed=cond["afferent_seed"] + j)
    est = loop.LoopSlipEstimator(model, meta, UnitTable.from_units(pop.units), dt)
    got = {}
    for s in range(0, shape[0] - block_bins + 1, block_bins):
        sl = slice(s, s + block_bins)
        block = pop.process(fz[sl], fx[sl], fy[sl], t0=s * dt)
        taxels = TaxelBlock("finger", s, s * dt, cfg.pitch_m, dt, fz[sl], fx[sl], fy[sl])
        share = est.update(block, taxels)
        end = s + block_bins - 1
        if (end + 1) % 10 == 0:
            got[(end + 1) // 10 - 1] = share
    mine = a["digit"] == j
    ticks = [t for t in a["tick"][mine] if t in got]
    assert len(ticks) > 30
    want = dict(zip(a["tick"][mine], expect[mine], strict=True))
    np.testing.assert_allclose([got[t] for t in ticks], [want[t] for t in ticks], atol=1e-9)
    est.reset()
    assert est.share is None


def test_estimator_refuses_bad_input(short):
    _params, _cond, (_f, _fl, _ts, dt, cfg) = short
    pop = AfferentPopulation(cfg.rows, cfg.cols, dt=dt, seed=0)
    units = UnitTable.from_units(pop.units)
    with pytest.raises(ModelFileError, match="not slip/loop"):
        loop.LoopSlipEstimator.from_file(model_paths("slip", "thesis")["trial"], units, dt)
    est = loop.LoopSlipEstimator.from_file(None, units, dt)
    z = np.zeros((1, cfg.rows, cfg.cols), np.float32)
    block = pop.process(z, z, z)
    with pytest.raises(UserError, match="needs the digit's latest taxel block"):
        est.update(block)
    small = AfferentPopulation(5, 5, dt=dt, seed=0)
    with pytest.raises(UserError, match="units, the estimator was built"):
        est.update(small.process(z[:, :5, :5], z[:, :5, :5], z[:, :5, :5]))


def test_loop_metrics_onset_latency_and_false_alarms():
    n = 60
    y = np.zeros(n)
    y[30:40] = 0.5                                     # one onset at tick 30
    est = np.zeros(n)
    est[32:40] = 0.6                                   # detected 20 ms late
    est[10] = 0.3                                      # one false alarm in the hold
    hold = np.zeros(n, bool)
    hold[:25] = True
    z = np.zeros(n, int)
    m = loop.loop_metrics(est, y, z, z, np.arange(n), hold, 0.01, 0.2)
    assert m["onsets"] == 1 and m["onsets_detected"] == 1
    assert m["onset_latency_ms_median"] == pytest.approx(20.0)
    assert m["false_alarms"] == 1 and m["steady_hold_s"] == pytest.approx(0.25)
    assert m["false_alarms_per_10s"] == pytest.approx(40.0)
    est[32:] = 0.0                                     # never detected
    assert loop.loop_metrics(est, y, z, z, np.arange(n), hold, 0.01, 0.2)["onsets_detected"] == 0


def test_cli_refuses_loop_for_friction(capsys):
    parser = argparse.ArgumentParser(prog="dexgrip")
    register_commands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["eval", "friction", "--protocol", "loop"])
    with pytest.raises(UserError, match="the in-loop protocol is slip's"):
        args.func(args)


def test_estimator_window_at_any_block_end(short):
    """Between ticks too (7-bin blocks): the window is the last 20 bins, oldest half first."""
    params, cond, (forces, _fl, _ts, dt, cfg) = short
    model, meta = loop.load_model(model_paths("slip", "loop")["trial"])
    shape = (forces.shape[0], cfg.rows, cfg.cols)
    fz, fx, fy = (forces[:, c, 0].reshape(shape) for c in range(3))
    seed = cond["afferent_seed"]
    full = AfferentPopulation(cfg.rows, cfg.cols, pitch_m=cfg.pitch_m, dt=dt, seed=seed)
    whole = full.process(fz, fx, fy, t0=0.0)
    ch = LD.unit_channels(full.units["cls"], full.units["x_m"], full.units["y_m"], params)
    bins = np.zeros((shape[0], LD.n_channels(params)))
    np.add.at(bins, (whole.bin_index, ch[whole.unit_index]), 1.0)
    pop = AfferentPopulation(cfg.rows, cfg.cols, pitch_m=cfg.pitch_m, dt=dt, seed=seed)
    est = loop.LoopSlipEstimator(model, meta, UnitTable.from_units(pop.units), dt)
    got, want = [], []
    for s in range(0, shape[0] - 7 + 1, 7):
        sl = slice(s, s + 7)
        share = est.update(pop.process(fz[sl], fx[sl], fy[sl], t0=s * dt),
                           TaxelBlock("thumb", s, s * dt, cfg.pitch_m, dt, fz[sl], fx[sl],
                                      fy[sl]))
        end = s + 6
        # the force memory: P, |Q|/P at the tick ends up to here, then this sample
        ticks = np.arange(9, end + 1, 10)
        heads = LD.force_head(fz[ticks], fx[ticks], fy[ticks], params) if ticks.size \
            else np.zeros((0, 2))
        now = None if (end + 1) % 10 == 0 else \
            LD.force_head(fz[end:end + 1], fx[end:end + 1], fy[end:end + 1], params)[0]
        x = np.concatenate([LD.window_features(bins, np.array([end]), 20, 2)[0],
                            LD.force_features(fz[end:end + 1], fx[end:end + 1],
                                              fy[end:end + 1], params)[0],
                            LD.memory_features(heads, params, now)[-1]])
        got.append(share)
        want.append(float(model.predict(x[None])[0]))
    assert np.ptp(want) > 0.3                  # the drop is in it
    np.testing.assert_allclose(got, want, atol=1e-9)


def test_force_memory_reads_the_history_not_only_the_frame():
    """Equal P and |Q|/P now, other pasts: a load that fell and came back is remembered."""
    params = {**LD.default_params(), "memory_ticks": [2, 5]}
    rise = np.array([[1.0, 0.1], [2.0, 0.2], [3.0, 0.3], [3.0, 0.4], [3.0, 0.4], [3.0, 0.4]])
    back = rise.copy()
    back[3:5, 1] = [0.7, 0.2]                 # a slip peak, then the load fell back
    a, b = LD.memory_features(rise, params), LD.memory_features(back, params)
    assert a.shape == (6, LD.n_memory(params)) == (6, 11)
    np.testing.assert_allclose(a[-1], [0, 0, 0.4, 0, 0, 0, 0, 0, 0, 2.0, 0.3])
    # P, QP less their max, max QP; w = 2: P, QP less max, P, QP less min; w = 5: the same
    np.testing.assert_allclose(b[-1], [0, -0.3, 0.7, 0, -0.3, 0, 0.2, 0, -0.3, 2.0, 0.3])
    assert np.array_equal(a[:3], b[:3])       # the same past, the same memory
    # one row with a current frame between tick ends = the row it would be at a tick end
    np.testing.assert_allclose(LD.memory_features(back[:-1], params, back[-1])[0], b[-1])
    # before the window is full, the extremes are over the ticks there are
    np.testing.assert_allclose(a[0], [0, 0, 0.1, 0, 0, 0, 0, 0, 0, 0, 0])


def test_controller_lifts_press_and_settle_the_hold_toward_the_slip_limit():
    """The controller's way of holding in the lifts: the preload's 6 N press, its grip law
    (1 + margin) x load / mu_s, the hold's margin settling toward the drawn m."""
    import dataclasses

    from dexgrip_ros.control.preload import PreloadParams
    from dexgrip_ros.control.scripted import (
        T_HOLD,
        T_LOAD,
        T_REPLACE,
        lift_command,
        profile_params,
    )

    params = LD.default_params()
    cond = {**LD.trial_conditions(params, K_TRIAL), "drop": "none", "press": True,
            "hold_margin": 0.05, "load_rate_scale": 1.0}
    cond["spec"] = dataclasses.replace(cond["spec"], surface_angle_deg=0.0).validate()  # flat
    prof = profile_params(cond["spec"])
    _W, mu, _ = prof

    def grip(t):
        return LD.trial_command(t, cond, prof)[0].grip_force_n

    def law(t, m):
        c = lift_command(t, cond["spec"], False, prof)
        return (1.0 + m) * c.load_force_thumb_n / mu

    peak = params["press_start_s"] + PreloadParams().ramp_s + 0.01
    assert grip(peak) == pytest.approx(PreloadParams().peak_n)
    assert grip(0.02) == pytest.approx(lift_command(0.02, cond["spec"], False, prof)
                                       .grip_force_n)             # closing as the script
    t = T_LOAD + 0.3                                              # loading, press relaxed
    assert grip(t) == pytest.approx(law(t, params["safety_margin"]))
    late = T_REPLACE - 0.01                                       # 2 time constants on
    m_late = 0.05 + 0.15 * np.exp(-(late - T_HOLD) / params["hold_decay_s"])
    assert grip(late) == pytest.approx(law(late, m_late))
    assert grip(late) < 1.1 * law(late, 0.0)                     # near the slip limit
    # the script's lift (no press, no margin) is untouched
    plain = {**cond, "press": False, "hold_margin": None}
    for t in (0.1, 0.5, 1.2, 2.2):
        assert LD.trial_command(t, plain, prof)[0].grip_force_n == \
            lift_command(t, cond["spec"], False, prof).grip_force_n


def test_lifts_without_the_controller_keys_draw_as_before():
    """The press and hold margin are drawn after the rest: a set without them (the same
    other keys) draws the same lifts, with neither."""
    params = LD.default_params()
    old = {k: v for k, v in params.items() if k not in ("press_p", "hold_margin_p")}
    for k in range(5):
        a, b = LD.trial_conditions(params, k), LD.trial_conditions(old, k)
        assert b["press"] is False and b["hold_margin"] is None
        for key in ("mu", "mu_dynamic", "mass_kg", "drop", "drop_share", "drop_start_s"):
            assert a[key] == b[key]


def test_alarm_onset_rule_ignores_a_plateau_dithering_at_the_threshold():
    """An estimate resting at the threshold is no alarm; a jump onto it is one."""
    est = np.array([0.09, 0.09, 0.11, 0.09, 0.12, 0.08, 0.11, 0.09, 0.02, 0.0, 0.2, 0.15, 0.05])
    plain = loop.alarm_series(est, 0.1, 1.0, 0.0)
    np.testing.assert_array_equal(plain, est >= 0.1)
    a = loop.alarm_series(est, 0.1)                         # RISE 0.1 over 3 ticks
    np.testing.assert_array_equal(a, [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 0])
    held = loop.alarm_series(est, 0.1, 0.25, 0.0)          # hysteresis instead
    np.testing.assert_array_equal(held, [0, 0, 1, 1, 1, 1, 1, 1, 0, 0, 1, 1, 1])
    n = est.size
    y, z, hold = np.zeros(n), np.zeros(n, int), np.ones(n, bool)
    fa = [loop.loop_metrics(est, y, z, z, np.arange(n), hold, 0.01, 0.1, *args)["false_alarms"]
          for args in ((1.0, 0.0), (), (0.25, 0.0))]
    assert fa == [4, 1, 2]


def test_estimator_alarm_follows_alarm_series(short):
    _params, _cond, (_f, _fl, _ts, dt, cfg) = short
    pop = AfferentPopulation(cfg.rows, cfg.cols, dt=dt, seed=0)
    est = loop.LoopSlipEstimator.from_file(None, UnitTable.from_units(pop.units), dt)
    shares = [0.0, 0.3, 0.2, 0.3, 0.01, 0.5]
    want = loop.alarm_series(np.array(shares), est.threshold)
    got, onsets = [], []
    for s in shares:
        est._net = lambda x, s=s: s                  # the network's answer, scripted
        z = np.zeros((10, cfg.rows, cfg.cols), np.float32)
        est.update(pop.process(z, z, z), TaxelBlock("thumb", 0, 0.0, cfg.pitch_m, dt, z, z, z))
        got.append(est.slipping)
        onsets.append(est.onset)
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(onsets, want & ~np.concatenate([[False], want[:-1]]))
    est.reset()
    assert not est.slipping and not est.onset


_SHAPE_KEYS = ("faces_p", "taper_p", "com_p")


def test_lifts_without_the_shape_keys_draw_as_before():
    """Two faces, taper and centre of mass come from a generator of their own: a set
    without those keys draws the same lifts (every other draw), on the flat uniform box."""
    params = LD.default_params()
    old = {k: v for k, v in params.items() if k not in _SHAPE_KEYS}
    for k in range(40):
        a, b = LD.trial_conditions(params, k), LD.trial_conditions(old, k)
        for key in ("mu", "mu_dynamic", "mass_kg", "load_rate_scale", "drop", "drop_share",
                    "drop_start_s", "drop_s", "drop_fall_s", "press", "hold_margin",
                    "afferent_seed", "sim_seed"):
            assert a[key] == b[key], (k, key)
        s = b["spec"]
        assert s.material_finger is None and s.surface_angle_deg == 0.0
        assert tuple(s.com_offset_m) == (0.0, 0.0, 0.0)
        assert b["mu_thumb"] == b["mu_finger"] == b["mu"] and b["taper_deg"] == 0.0
        # the lift's own face stays on one digit
        faces = a["spec"].face_materials
        assert b["spec"].material in (faces["thumb"], faces["finger"])


def test_shape_draws_two_faces_tapers_and_centres_within_their_ranges():
    params = LD.default_params()
    conds = [LD.trial_conditions(params, k) for k in range(400)]
    two = [c for c in conds if c["mu_thumb"] != c["mu_finger"]]
    taper = [c["taper_deg"] for c in conds if c["taper_deg"] != 0.0]
    com = [c for c in conds if c["com_x_mm"] or c["com_z_mm"]]
    # shares near the drawn probabilities (a few are drawn again for the actuators)
    assert 0.18 < len(two) / 400 < 0.32 and 0.18 < len(taper) / 400 < 0.32
    assert 0.05 < len(com) / 400 < 0.16
    # which digit's face is odd: both
    odd_thumb = sum(c["mu_thumb"] != c["mu"] for c in two)
    assert 0 < odd_thumb < len(two)
    lo, hi = params["faces_mu"]
    for c in two:
        for d in ("thumb", "finger"):
            assert lo <= c[f"mu_{d}"] <= hi
            assert 0.8 * c[f"mu_{d}"] - 1e-4 <= c[f"mu_d_{d}"] <= c[f"mu_{d}"]
    assert min(taper) >= -20.0 and max(taper) <= 20.0 and min(taper) < -10 < 10 < max(taper)
    for c in com:
        assert abs(c["com_x_mm"]) <= 15.0 and abs(c["com_z_mm"]) <= 25.0
    for c in conds:                     # every lift's script within the actuators' limit
        assert LD.lift_feasible(c["spec"])


def test_lift_profile_reads_the_slipperier_and_the_tapered_face():
    """The lift's grip on a tapered face: the mu whose flat slip ratio is the controller's
    shaped ratio (phase.shape_ratio); flat faces: the script's profile, bit for bit."""
    import dataclasses

    from dexgrip_ros.control.phase import shape_ratio
    from dexgrip_ros.control.scripted import profile_params
    from dexgrip_ros.core.materials import Material

    spec = LD.trial_conditions(LD.default_params(), K_TRIAL)["spec"]
    flat = dataclasses.replace(spec, material=Material.uniform(0.8, "a", 1000.0, 0.7),
                               material_finger=Material.uniform(0.3, "b", 1000.0, 0.25),
                               surface_angle_deg=0.0).validate()
    assert LD.lift_profile(flat) == profile_params(flat) == (flat.weight_n, 0.3, 0.25)
    for deg in (-20.0, -7.5, 12.0):
        tap = dataclasses.replace(flat, surface_angle_deg=deg).validate()
        W, mu, mu_d = LD.lift_profile(tap)
        assert W == flat.weight_n
        for m, m0 in ((mu, 0.3), (mu_d, 0.25)):
            assert 1.0 / m == pytest.approx(shape_ratio(1.0 / m0, tap.alpha_rad, 1e9),
                                            rel=1e-12)
            assert (m > m0) == (deg < 0)        # a face widening upward wedges the object
    # a face the grip cannot load (tan a >= mu): mu 0, not feasible
    steep = dataclasses.replace(flat, surface_angle_deg=20.0).validate()
    assert LD.lift_profile(steep)[2] == 0.0 and not LD.lift_feasible(steep)


def test_two_face_lift_slips_on_the_slipperier_face():
    """The digits' own faces reach the world: gripped for the slipperier (finger) face,
    the finger's contact slips more in the hold than the grippy thumb's."""
    import dataclasses

    from dexgrip_ros.core.materials import Material

    params = LD.default_params()
    cond = LD.trial_conditions(params, K_TRIAL)
    spec = dataclasses.replace(cond["spec"], material=Material.uniform(1.1, "a", 1000.0, 1.0),
                               material_finger=Material.uniform(0.3, "b", 1000.0, 0.27),
                               surface_angle_deg=0.0, com_offset_m=(0.0, 0.0, 0.0),
                               mass_kg=0.3).validate()
    cond = {**cond, "spec": spec, "drop": "none", "press": False, "hold_margin": 0.05,
            "load_rate_scale": 1.0}
    _forces, flags, ts, _dt, _cfg = LD.simulate(cond, 1.3, params["sensor_noise_n"])
    hold = np.flatnonzero(ts >= 1.0)
    con = flags[hold, 0].sum(axis=2)                      # [steps, digit]
    share = (flags[hold, 0] & flags[hold, 1]).sum(axis=2) / np.maximum(con, 1)
    assert con.min() > 0
    thumb, finger = share.mean(axis=0)
    assert finger > thumb + 0.1, (thumb, finger)


def test_tapered_lift_is_gripped_for_its_taper(monkeypatch):
    """A face narrowing upward (+20 deg, mu 0.5) needs ~5x the flat face's grip: the
    lift's grip reads the tapered face (lift_profile) and holds the object, where the
    flat face's grip lets it fall before 1.6 s."""
    import dataclasses

    from dexgrip_ros.control import scripted
    from dexgrip_ros.core.materials import Material

    params = LD.default_params()
    cond = LD.trial_conditions(params, K_TRIAL)
    spec = dataclasses.replace(cond["spec"], material=Material.uniform(0.5, "a", 1000.0, 0.45),
                               material_finger=None, surface_angle_deg=20.0,
                               com_offset_m=(0.0, 0.0, 0.0), mass_kg=0.3).validate()
    cond = {**cond, "spec": spec, "drop": "none", "press": False, "hold_margin": None,
            "load_rate_scale": 1.0}

    def held():
        flags = LD.simulate(cond, 1.6, params["sensor_noise_n"])[1]
        return bool(flags[-1, 0].sum(axis=1).min() > 0)

    assert held()
    monkeypatch.setattr(LD, "lift_profile", scripted.profile_params)
    assert not held()


def test_controller_lifts_keep_the_margin_on_the_friction_of_a_face_narrowing_upward():
    """On a face narrowing upward the lift's grip law is at least the grip of a face
    (1 + m) x slipperier (the controller's taper_friction_margin); on widening and flat
    faces the grip margin alone; the grip never above the actuators' limit."""
    import dataclasses

    from dexgrip_ros.control.phase import shape_ratio
    from dexgrip_ros.control.scripted import MAX_FORCE_N, T_HOLD, T_REPLACE, lift_command

    params = LD.default_params()
    base = {**LD.trial_conditions(params, K_TRIAL), "drop": "none", "press": False,
            "hold_margin": 0.3, "load_rate_scale": 1.0}
    late = T_REPLACE - 0.01
    m = 0.3 + (params["safety_margin"] - 0.3) * np.exp(-(late - T_HOLD) / params["hold_decay_s"])
    for deg in (15.0, -15.0, 0.0):
        spec = dataclasses.replace(base["spec"], surface_angle_deg=deg, mass_kg=0.2).validate()
        cond = {**base, "spec": spec}
        prof = LD.lift_profile(spec)
        lf = lift_command(late, spec, False, prof).load_force_thumb_n
        g = LD.trial_command(late, cond, prof)[0].grip_force_n
        grip_law = (1.0 + m) * lf / prof[1]
        mu = prof[1] if deg == 0.0 else min(f.mu_static for f in spec.face_materials.values())
        friction_law = lf * shape_ratio((1.0 + m) / mu, spec.alpha_rad, 1e9)
        if deg > 0:
            assert friction_law > 1.05 * grip_law
            assert g == pytest.approx(friction_law, rel=1e-9)
        else:
            assert g == pytest.approx(grip_law, rel=1e-9)
        off = {**cond, "params": {**params, "taper_friction_margin": False}}
        assert LD.trial_command(late, off, prof)[0].grip_force_n == pytest.approx(grip_law)
    from dexgrip_ros.core.materials import Material

    # mu 0.5 at +19 deg with the margin 1: (1 + m) / mu is past the friction cone
    cone = dataclasses.replace(base["spec"], material=Material.uniform(0.5, "c", 1000.0, 0.45),
                               surface_angle_deg=19.0, mass_kg=0.5).validate()
    cond = {**base, "spec": cone, "hold_margin": 1.0}
    assert LD.tapered_mu(0.5 / 1.9, cone.alpha_rad) == 0.0
    assert LD.trial_command(late, cond, LD.lift_profile(cone))[0].grip_force_n == MAX_FORCE_N
