"""Afferent population model on synthetic force profiles (no simulator, no ROS)."""

from __future__ import annotations

import numpy as np
import pytest

from dexgrip_ros.afferents.model import (
    FA_I,
    FA_II,
    SA_I,
    SA_II,
    AfferentInputError,
    AfferentLayout,
    AfferentParams,
    AfferentPopulation,
)
from dexgrip_ros.afferents.params import TABLE_3_1, AfferentParamError, ClassParams
from dexgrip_ros.errors import UserError

R, C = 5, 9
NOISE_N = 1e-8  # the simulator's taxel noise floor per sample (SkinConfig.noise_n)


def ramp_hold_release(dt=1e-3, peak=0.03, ramp=0.1, hold=0.6, rest=0.1, shear=0.3,
                      noise=NOISE_N, seed=1, rows=R, cols=C):
    """Press (peak N per taxel), hold, release; with white sensor noise while in contact."""
    n = int(round((2 * rest + 2 * ramp + hold) / dt))
    t = np.arange(n) * dt
    up = np.clip((t - rest) / ramp, 0, 1)
    down = np.clip((rest + 2 * ramp + hold - t) / ramp, 0, 1)
    env = np.minimum(up, down)
    z = np.broadcast_to(peak * env[:, None, None], (n, rows, cols)).copy()
    rng = np.random.default_rng(seed)
    touching = (env > 0)[:, None, None]
    z = np.maximum(z + rng.normal(0, noise, z.shape) * touching, 0)
    y = shear * z + rng.normal(0, noise, z.shape) * touching
    x = rng.normal(0, noise, z.shape) * touching
    phases = {"rest": (0, rest), "ramp": (rest, rest + ramp),
              "hold": (rest + ramp + 0.1, rest + ramp + hold),  # after the dynamic phase
              "release": (rest + ramp + hold, rest + 2 * ramp + hold),
              "after": (rest + 2 * ramp + hold + 0.02, 2 * rest + 2 * ramp + hold)}
    return t, z, x, y, phases


def rates(pop, spikes_dense, t, window, code):
    """Mean rate (imp/s per unit) of a class within a time window."""
    sl = pop.class_slice(code)
    m = (t >= window[0]) & (t < window[1])
    n_units = sl.stop - sl.start
    return spikes_dense[m, sl].sum() / n_units / (m.sum() * pop.dt)


def run(pop, z, x, y, block=None):
    if block is None:
        return pop.process(z, x, y).dense()
    return np.concatenate([pop.process(z[i:i + block], x[i:i + block], y[i:i + block]).dense()
                           for i in range(0, len(z), block)])


# ----------------------------------------------------------------------------- layout
def test_default_layout_counts_and_codes():
    pop = AfferentPopulation(3, 19)
    u = pop.units
    counts = {c: int(np.sum(u["cls"] == c)) for c in (FA_I, SA_I, FA_II, SA_II)}
    assert counts == {FA_I: 57, SA_I: 57, FA_II: 1, SA_II: 7}
    assert pop.n_units == len(u) == 122
    assert (FA_I, SA_I, FA_II, SA_II) == (0, 1, 2, 3)
    # FA-I/SA-I: 1-taxel fields at the taxel centres, origin at the grid centre
    fa = u[u["cls"] == FA_I]
    assert np.all(fa["field_taxels"] == 1)
    assert np.isclose(fa["x_m"].min(), -9e-3) and np.isclose(fa["x_m"].max(), 9e-3)
    assert np.isclose(fa["y_m"].min(), -1e-3) and np.isclose(fa["y_m"].max(), 1e-3)
    # FA-II sees the whole digit
    assert u[u["cls"] == FA_II]["field_taxels"][0] == 57


def test_sa_ii_fields_have_21_taxels_inside_the_grid():
    pop = AfferentPopulation(11, 11, pitch_m=1e-3)
    sa2 = pop.units[pop.units["cls"] == SA_II]
    assert len(sa2) == 16  # every 3 taxels, centred: rows/cols 1, 4, 7, 10
    inner = sa2[(sa2["row"] >= 2) & (sa2["row"] <= 8) & (sa2["col"] >= 2) & (sa2["col"] <= 8)]
    assert len(inner) and np.all(inner["field_taxels"] == 21)
    # field sums equal a brute-force disc sum
    F = np.random.default_rng(0).random((3, 4, 121)).astype(np.float32)
    S = pop._sa2_sums(F)
    rr, cc = np.divmod(np.arange(121), 11)
    for k, (r0, c0) in enumerate(zip(sa2["row"], sa2["col"], strict=True)):
        m = (rr - r0) ** 2 + (cc - c0) ** 2 <= 5
        assert np.allclose(S[:, :, k], F[:, :, m].sum(axis=-1), atol=1e-5)


def test_layout_is_configurable():
    lay = AfferentLayout(fa_i_per_taxel=2, sa_i_per_taxel=1, sa_ii_stride=0, fa_ii_units=3)
    pop = AfferentPopulation(3, 4, layout=lay)
    u = pop.units["cls"]
    assert [int(np.sum(u == c)) for c in (FA_I, SA_I, FA_II, SA_II)] == [24, 12, 3, 0]
    t, z, x, y, _ = ramp_hold_release(rows=3, cols=4)
    d = run(pop, z, x, y)
    assert d.shape == (len(t), 39)
    with pytest.raises(AfferentParamError):
        AfferentLayout(sa_ii_stride=-1)


# ------------------------------------------------------------------- reproducibility
def test_same_seed_same_spikes_bit_for_bit_and_seeds_differ():
    t, z, x, y, _ = ramp_hold_release()
    a = AfferentPopulation(R, C, seed=3).process(z, x, y)
    b = AfferentPopulation(R, C, seed=3).process(z, x, y)
    c = AfferentPopulation(R, C, seed=4).process(z, x, y)
    assert len(a) > 100
    assert np.array_equal(a.unit_index, b.unit_index)
    assert np.array_equal(a.bin_index, b.bin_index)
    assert not np.array_equal(a.dense(), c.dense())


def test_block_size_does_not_change_the_spikes():
    t, z, x, y, _ = ramp_hold_release()
    whole = run(AfferentPopulation(R, C, seed=2), z, x, y)
    for block in (1, 7, 64):
        assert np.array_equal(run(AfferentPopulation(R, C, seed=2), z, x, y, block), whole)


def test_the_compiled_entry_gives_the_dispatchers_spikes_and_odd_frames_take_the_dispatcher(
        monkeypatch):
    """process() calls run_block's compiled code directly after its first block
    (model.py: the dispatcher's typing of the Generators is a third of a block's cost);
    the spikes are those of the dispatcher, bit for bit, and frames of another numba
    type (read-only) still go through the dispatcher."""
    from dexgrip_ros.afferents import kernels

    t, z, x, y, _ = ramp_hold_release()
    frozen = [np.array(a, np.float32) for a in (z, x, y)]
    for a in frozen:
        a.setflags(write=False)
    blocks = range(0, len(z), 10)
    slow = AfferentPopulation(R, C, seed=2)
    via_dispatcher = np.concatenate([slow.process(*(a[i:i + 10] for a in frozen)).dense()
                                     for i in blocks])
    assert slow._run_entry is None                     # read-only frames: never bypassed
    fast = AfferentPopulation(R, C, seed=2)
    out = [fast.process(z[:10], x[:10], y[:10]).dense()]
    assert fast._run_entry is not None
    dispatcher = kernels.run_block

    def no_dispatch(*args):
        raise AssertionError("the dispatcher was called for plain frames")
    monkeypatch.setattr(kernels, "run_block", no_dispatch)
    out += [fast.process(z[i:i + 10], x[i:i + 10], y[i:i + 10]).dense() for i in blocks[1:30]]
    monkeypatch.setattr(kernels, "run_block", dispatcher)
    out += [fast.process(*(a[i:i + 10] for a in frozen)).dense() for i in blocks[30:40]]
    out += [fast.process(z[i:i + 10], x[i:i + 10], y[i:i + 10]).dense() for i in blocks[40:]]
    assert np.array_equal(np.concatenate(out), via_dispatcher)
    assert via_dispatcher.sum() > 100
    fast.reset()
    assert fast._run_entry is None                     # looked up again after a reset


def test_reset_repeats_the_stream():
    t, z, x, y, _ = ramp_hold_release()
    pop = AfferentPopulation(R, C, seed=5)
    first = run(pop, z, x, y, 50)
    pop.reset()
    assert pop.time_next is None
    assert np.array_equal(run(pop, z, x, y, 50), first)
    pop.reset(seed=6)
    assert not np.array_equal(run(pop, z, x, y, 50), first)


def test_sparse_and_dense_agree():
    t, z, x, y, _ = ramp_hold_release()
    blk = AfferentPopulation(R, C).process(z, x, y, t0=2.0)
    d = blk.dense()
    assert d.shape == (len(t), blk.n_units) and d.sum() == len(blk)
    assert np.array_equal(np.bincount(blk.unit_index, minlength=blk.n_units), d.sum(axis=0))
    assert np.all(np.diff(blk.bin_index) >= 0)
    assert np.isclose(blk.times().min(), 2.0 + blk.bin_index.min() * 1e-3)


# ------------------------------------------------------------------- response classes
def test_ramp_hold_release_signatures():
    t, z, x, y, ph = ramp_hold_release()
    pop = AfferentPopulation(R, C, seed=0)
    d = run(pop, z, x, y)

    def r(code, phase):
        return rates(pop, d, t, ph[phase], code)

    # nothing fires before contact
    assert d[t < ph["rest"][1]].sum() == 0
    # FA-I: on and off responses, (nearly) silent in the steady hold
    assert r(FA_I, "ramp") > 20 and r(FA_I, "release") > 20
    assert r(FA_I, "hold") < 0.1 * r(FA_I, "ramp")
    # SA-I: dynamic response plus a sustained discharge through the hold
    assert r(SA_I, "ramp") > 10 and r(SA_I, "hold") > 5
    # SA-II: sustained, regular discharge while loaded
    assert r(SA_II, "hold") > 5
    # everything silent after release
    assert r(SA_I, "after") < 1 and r(SA_II, "after") < 1 and r(FA_I, "after") < 1
    # FA-II: a transient detector. The ramp's corners (force-rate steps) excite the
    # 245-375 Hz band; a constant rate and a steady force do not.
    fa2 = d[:, pop.class_slice(FA_II)].sum(axis=1)
    corners = (ph["ramp"][0], ph["ramp"][1], ph["release"][0], ph["release"][1])
    near = np.zeros(t.size, bool)
    for c in corners:
        near |= (t >= c) & (t < c + 0.03)
    assert fa2[near].sum() >= 4
    assert fa2[~near].sum() == 0


def test_sa_rates_scale_with_force():
    rates_by_peak = []
    for peak in (0.01, 0.03, 0.06):
        t, z, x, y, ph = ramp_hold_release(peak=peak)
        pop = AfferentPopulation(R, C, seed=0)
        d = run(pop, z, x, y)
        rates_by_peak.append((rates(pop, d, t, ph["hold"], SA_I),
                              rates(pop, d, t, ph["hold"], SA_II)))
    sa1, sa2 = zip(*rates_by_peak, strict=True)
    assert sa1[0] < sa1[1] < sa1[2]
    assert sa2[0] < sa2[1] < sa2[2]


def vibration(freq, amp=0.03, dt=1e-3, dur=0.3, base=0.5, rows=R, cols=C):
    """Whole-digit normal-force vibration (total amplitude amp N) on a steady press."""
    n = int(round(dur / dt))
    t = np.arange(n) * dt
    on = (t >= 0.1) & (t < 0.2)
    total = base + amp * np.sin(2 * np.pi * freq * t) * on
    z = np.broadcast_to((total / (rows * cols))[:, None, None], (n, rows, cols)).copy()
    return t, z, np.zeros_like(z), np.zeros_like(z), on


def test_fa_ii_is_tuned_to_about_300_hz():
    counts = {}
    for f in (30.0, 100.0, 300.0):
        t, z, x, y, on = vibration(f, amp=1e-4)   # 0.1 mN: a few times threshold
        pop = AfferentPopulation(R, C, seed=0)
        d = run(pop, z, x, y)
        counts[f] = int(d[:, pop.class_slice(FA_II)].sum())
        # silent on the steady press (the band-pass rings for a few ms after the stop)
        steady = (t < 0.1) | (t >= 0.23)
        assert d[steady, pop.class_slice(FA_II)].sum() == 0
    assert counts[300.0] >= 10  # >= 100 imp/s during a 100 ms burst
    assert counts[300.0] > 3 * max(counts[30.0], 1)
    assert counts[300.0] > counts[100.0]


def test_fa_ii_band_pass_gain():
    pop = AfferentPopulation(R, C)
    from scipy import signal
    w, h = signal.sosfreqz(pop._sos, worN=[30, 100, 245, 300, 375, 450], fs=1 / pop.dt)
    g = np.abs(h)
    assert g[3] > 0.95  # pass band
    assert 0.6 < g[2] < 0.8 and 0.6 < g[4] < 0.8  # -3 dB at the corners
    assert g[0] < 0.01 and g[1] < 0.1


def slip_step(dt=1e-3, peak=0.03, jump=0.01, rows=R, cols=C, seed=1):
    """Steady press with shear; at t = 0.3 s the shear of the outer taxels snaps by `jump` N."""
    n = int(round(0.5 / dt))
    t = np.arange(n) * dt
    z = np.full((n, rows, cols), peak)
    y = np.full((n, rows, cols), 0.3 * peak)
    outer = np.zeros((rows, cols), bool)
    outer[[0, -1], :] = True
    outer[:, [0, -1]] = True
    snap = np.clip((t - 0.3) / 0.005, 0, 1)  # over 5 ms
    y -= jump * snap[:, None, None] * outer
    rng = np.random.default_rng(seed)
    z = np.maximum(z + rng.normal(0, NOISE_N, z.shape), 0)
    return t, z, rng.normal(0, NOISE_N, z.shape), y + rng.normal(0, NOISE_N, z.shape), outer


def test_slip_evokes_a_fa_i_burst_with_physiological_peak_rate():
    t, z, x, y, outer = slip_step()
    pop = AfferentPopulation(R, C, seed=0)
    pop.process(z[:200], x[:200], y[:200])  # settle
    d = pop.process(z[200:], x[200:], y[200:]).dense()
    t = t[200:]
    fa = d[:, pop.class_slice(FA_I)]
    before = fa[(t >= 0.25) & (t < 0.3)].sum()
    burst = fa[(t >= 0.3) & (t < 0.33)]
    assert before <= 2
    assert burst.sum() >= 10
    # peak rate (10 ms window) of the busiest unit: a burst, up to about 300 imp/s
    busiest = fa[:, np.argmax(fa.sum(axis=0))].astype(float)
    peak = np.convolve(busiest, np.ones(10), mode="valid").max() / 0.010
    assert 100 <= peak <= 400


def test_finer_dt_gives_the_same_rates():
    out = {}
    for dt in (1e-3, 2.5e-4):
        t, z, x, y, ph = ramp_hold_release(dt=dt, noise=0.0)
        res = []
        for seed in range(4):
            pop = AfferentPopulation(R, C, dt=dt, seed=seed)
            d = run(pop, z, x, y)
            res.append([rates(pop, d, t, ph[p], c) for c, p in
                        ((FA_I, "ramp"), (SA_I, "hold"), (SA_II, "hold"), (FA_I, "release"))])
        out[dt] = np.mean(res, axis=0)
    assert np.allclose(out[1e-3], out[2.5e-4], rtol=0.15), out
    # FA-II: the 300 Hz response is the same too
    fa2 = {}
    for dt in (1e-3, 2.5e-4):
        t, z, x, y, on = vibration(300.0, amp=1e-4, dt=dt)   # below saturation
        n = [run(AfferentPopulation(R, C, dt=dt, seed=s), z, x, y)[:, -1].sum() for s in range(4)]
        fa2[dt] = np.mean(n)
    assert abs(fa2[1e-3] - fa2[2.5e-4]) <= 0.25 * fa2[1e-3] + 2, fa2


def test_dt_too_coarse_for_the_fa_ii_band_is_rejected():
    with pytest.raises(AfferentParamError, match="Nyquist"):
        AfferentPopulation(R, C, dt=2e-3)


def test_refractory_period_is_optional_and_enforced():
    t, z, x, y, outer = slip_step(jump=0.03)
    params = AfferentParams()
    assert all(params.by_code(c).refractory_s == 0 for c in (FA_I, SA_I, FA_II, SA_II))
    params = params.with_class("FA_I", refractory_s=0.005).with_class("SA_I", refractory_s=0.005)
    pop = AfferentPopulation(R, C, params=params, seed=0)
    d = pop.process(z, x, y).dense()
    for code in (FA_I, SA_I):
        sl = pop.class_slice(code)
        for u in range(sl.start, sl.stop):
            s = np.flatnonzero(d[:, u])
            if s.size > 1:
                assert np.diff(s).min() >= 5
    assert d[:, pop.class_slice(FA_I)].sum() > 0


def test_sa_i_intervals_are_irregular_sa_ii_regular():
    t, z, x, y, ph = ramp_hold_release(peak=0.06, hold=2.0, noise=0.0)
    pop = AfferentPopulation(R, C, seed=0)
    d = run(pop, z, x, y)
    m = (t >= ph["hold"][0]) & (t < ph["hold"][1])

    def cv(code):
        sl = pop.class_slice(code)
        isis = np.concatenate([np.diff(np.flatnonzero(d[m, u])) for u in range(sl.start, sl.stop)])
        return isis.std() / isis.mean()

    assert 0.6 < cv(SA_I) < 1.3  # Poisson-like
    assert cv(SA_II) < 0.3  # regular


# ---------------------------------------------------------------------- bad input
def good_block(T=20, rows=R, cols=C):
    z = np.full((T, rows, cols), 0.03)
    return z, 0.1 * z, 0.2 * z


@pytest.mark.parametrize("bad", ["shape", "nan", "inf", "negative", "grid", "ndim", "dtype"])
def test_bad_blocks_are_rejected_and_leave_the_state_valid(bad):
    z, x, y = good_block()
    ref = AfferentPopulation(R, C, seed=1)
    pop = AfferentPopulation(R, C, seed=1)
    a1 = ref.process(z, x, y)
    b1 = pop.process(z, x, y)
    assert np.array_equal(a1.dense(), b1.dense())
    zb, xb, yb = z.copy(), x.copy(), y.copy()
    if bad == "shape":
        xb = xb[:-1]
    elif bad == "nan":
        yb[5, 1, 1] = np.nan
    elif bad == "inf":
        zb[-1, 0, 0] = np.inf
    elif bad == "negative":
        zb[3, 2, 2] = -0.02
    elif bad == "grid":
        zb, xb, yb = good_block(rows=R + 1)
    elif bad == "ndim":
        zb = zb[..., None]
    elif bad == "dtype":
        zb = zb.astype(str)
    with pytest.raises(AfferentInputError) as exc:
        pop.process(zb, xb, yb)
    assert isinstance(exc.value, UserError) and str(exc.value)
    # the population carries on exactly as if the bad block had never come
    a2 = ref.process(z, x, y)
    b2 = pop.process(z, x, y)
    assert np.array_equal(a2.dense(), b2.dense())
    assert b2.t0 == a2.t0


def test_time_going_backwards_is_rejected_gap_is_allowed():
    z, x, y = good_block(T=10)
    pop = AfferentPopulation(R, C)
    pop.process(z, x, y, t0=1.0)
    assert np.isclose(pop.time_next, 1.010)
    with pytest.raises(AfferentInputError, match="backwards"):
        pop.process(z, x, y, t0=1.005)
    blk = pop.process(z, x, y, t0=1.0101)  # within half a sample: contiguous
    assert np.isclose(blk.t0, 1.010)
    blk = pop.process(z, x, y, t0=1.5)  # a dropped stretch
    assert np.isclose(blk.t0, 1.5) and np.isclose(pop.time_next, 1.51)
    with pytest.raises(AfferentInputError, match="finite"):
        pop.process(z, x, y, t0=float("nan"))


def test_single_frame_and_empty_block():
    pop = AfferentPopulation(R, C)
    z, x, y = good_block(T=1)
    blk = pop.process(z[0], x[0], y[0])
    assert blk.n_bins == 1
    e = np.zeros((0, R, C))
    blk = pop.process(e, e, e)
    assert blk.n_bins == 0 and len(blk) == 0


def test_small_negative_normal_noise_is_clipped_larger_rejected():
    z, x, y = good_block()
    z[0, 0, 0] = -0.004  # sensor noise around zero
    AfferentPopulation(R, C).process(z, x, y)
    with pytest.raises(AfferentInputError, match="negative"):
        AfferentPopulation(R, C, negative_tolerance_n=0.0).process(z, x, y)


# ---------------------------------------------------------------------- parameters
def test_params_defaults_use_table_3_1_and_validate():
    p = AfferentParams()
    assert p.fa_i.weights == (0.0, 2.5, 0.0, 1.5, 0.0, 1.5)
    assert p.sa_i.weights == (8.0, 1.0, 5.0, 0.5, 2.0, 0.25)
    # FA-II: Table 3.1's normal weight, also applied to the tangential forces
    assert p.fa_ii.weights == (1.1, 0.0, 1.1, 0.0, 1.1, 0.0)
    assert TABLE_3_1["FA_II"] == (1.1, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert p.sa_ii.weights == (6.5, 0.2, 2.5, 0.2, 2.5, 0.2)
    assert p.fa_ii_band_hz == (245.0, 375.0)
    for bad in ({"gain": -1.0}, {"threshold": float("nan")}, {"isi_cv": 0.0},
                {"weights": (1, 2, 3)}, {"isi_model": "cauchy"}, {"max_rate_hz": 0.0}):
        with pytest.raises(AfferentParamError):
            p.with_class("FA_I", **bad)
    with pytest.raises(AfferentParamError):
        p.with_class("FA_III", gain=1.0)
    with pytest.raises(AfferentParamError, match="1/dt"):
        AfferentPopulation(R, C, params=p.with_class("SA_I", max_rate_hz=1500.0))
    q = AfferentParams.from_dict({"FA_I": {"gain": 12.0}, "deriv_window_s": 0.0})
    assert q.fa_i.gain == 12.0 and q.deriv_window_s == 0.0
    assert AfferentParams.from_dict(q.to_dict()) == q
    with pytest.raises(AfferentParamError):
        AfferentParams.from_dict({"FA_I": {"gian": 1.0}})
    assert isinstance(ClassParams(weights=(0,) * 6, gain=1, threshold=0).gain, float)


def test_original_intensity_noise_mode_runs_and_is_seeded():
    params = AfferentParams().with_class("FA_I", noise=0.2)
    t, z, x, y, _ = ramp_hold_release()
    a = AfferentPopulation(R, C, params=params, seed=1).process(z, x, y).dense()
    b = AfferentPopulation(R, C, params=params, seed=1).process(z, x, y).dense()
    assert np.array_equal(a, b)


def test_the_benchmark_populations_fit_the_grid_bound():
    """`dexgrip bench afferents` (up to 100 000 units) stays inside the population's bounds."""
    from dexgrip_ros.afferents.bench import DEFAULT_UNITS, grid_for_units
    from dexgrip_ros.afferents.model import MAX_GRID_SIDE

    for n in DEFAULT_UNITS:
        rows, cols = grid_for_units(n)
        assert rows <= MAX_GRID_SIDE and cols <= MAX_GRID_SIDE, (n, rows, cols)
    with pytest.raises(UserError, match="rows: expected an integer in 1..256"):
        AfferentPopulation(MAX_GRID_SIDE + 1, 3)
