"""Table 2.1 in the simulated grip-lift, and the friction signature of the press.

One scripted lift with a slip perturbation is simulated per module and shared;
each row of Table 2.1 (thesis l. 296-305) is a test.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("dexgrip_ros.sim.lift",
                    reason="simulator (dexgrip_ros.sim.lift) not available")

from dexgrip_ros.afferents import experiments as ex  # noqa: E402
from dexgrip_ros.afferents.model import FA_I, FA_II, SA_I, SA_II  # noqa: E402


@pytest.fixture(scope="module")
def run():
    return ex.simulate_signatures(seed=0)


@pytest.fixture(scope="module")
def result(run):
    return ex.run_signatures(seed=0, run=run)


def counts(run, a, b):
    return run.counts((a, b))


def rate(run, a, b, cls):
    return run.rates((a, b))[cls]


def around(run, name, before=0.03, after=0.03):
    t0 = run.record.event(name)[0]
    return t0 - before, t0 + after


def test_json_shape(result):
    names = [e["event"] for e in result["events"]]
    assert names == ["contact", "loading", "liftoff", "hold", "slip", "table_contact", "release"]
    for e in result["events"]:
        assert e["duration_s"] > 0
        assert set(e["counts"]) == {"FA_I", "SA_I", "FA_II", "SA_II"}
        assert all(isinstance(v, int) and v >= 0 for v in e["counts"].values())
    json.dumps(result, allow_nan=False)


def test_first_contact_fa_i_and_sa_i(run):
    """Row 1: first contact is signalled by SA-I and FA-I."""
    t_touch = run.record.event("contact")[0]
    before = counts(run, 0.0, t_touch - 0.005)
    touch = counts(run, t_touch, t_touch + 0.05)
    assert before["FA_I"] == 0 and before["SA_I"] == 0
    assert touch["FA_I"] >= 20 and touch["SA_I"] >= 20
    assert rate(run, t_touch, t_touch + 0.05, "FA_I") > 10  # imp/s per touched unit


def test_release_fa_i_and_sa_i(run, result):
    """Row 1: loss of contact (release) is signalled by FA-I and SA-I bursts."""
    rel = next(e for e in result["events"] if e["event"] == "release")
    quiet = result["reference"]["steady_hold"]
    per_s = {k: rel["counts"][k] / rel["duration_s"] for k in ("FA_I", "SA_I")}
    quiet_s = {k: quiet["counts"][k] / quiet["duration_s"] for k in ("FA_I", "SA_I")}
    assert per_s["FA_I"] > 20 * max(quiet_s["FA_I"], 1.0)
    assert rel["counts"]["SA_I"] > 100
    # and after the last contact everything falls silent
    t_end = run.record.event("release")[1]
    assert sum(counts(run, t_end + 0.02, run.t[-1] + 1e-3).values()) <= 5


def fa_ii_input(run, digit):
    """The FA-II intensity before threshold, recomputed independently of the model:
    band-passed (245-375 Hz) total forces of the digit's taxels (those above
    ``fa_ii_contact_n`` if it is > 0), weighted magnitude."""
    from scipy import signal

    p = run.populations[digit].params
    rec = run.record
    sos = signal.butter(p.fa_ii_order, p.fa_ii_band_hz, btype="bandpass", fs=1 / rec.dt,
                        output="sos")
    z = rec.normal_n[digit]
    g = z > p.fa_ii_contact_n if p.fa_ii_contact_n > 0 else np.ones(z.shape, bool)
    w = p.fa_ii.weights
    out = 0.0
    for k, a in ((w[0], z), (w[2], rec.shear_y_n[digit]), (w[4], rec.shear_x_n[digit])):
        tot = (a * g).sum(axis=(1, 2))
        out = out + (k * signal.sosfilt(sos, tot - tot[0])) ** 2
    return np.sqrt(out)


def test_table_contact_fa_ii_silent_in_steady_hold(run, result):
    """Row 6: FA-II at table contact; (near) silent in a steady hold and a slow ramp."""
    table = counts(run, *around(run, "table_contact", before=0.005, after=0.02))["FA_II"]
    quiet = result["reference"]["steady_hold"]
    assert table >= 3
    assert quiet["duration_s"] >= 0.1
    assert quiet["counts"]["FA_II"] <= 1
    load = run.record.event("loading")
    assert counts(run, load[0], load[0] + 0.25)["FA_II"] <= 1


def test_liftoff_fa_ii(run):
    """Row 2: FA-II bursts at the start of the vertical movement, in both digits.

    The burst follows the moment the table lets go (the support force reaching 0):
    nothing in the last 100 ms of loading, a few spikes per digit within 20 ms after.
    The input is the band-passed jerk of a quasi-static lift-off, ≈ 1.8 x the FA-II
    threshold and ≈ 3 x what the smooth loading puts into the band (docs/AFFERENTS.md).
    """
    lo = run.record.event("liftoff")[0]
    for d in run.spikes:
        before = run.counts((lo - 0.1, lo), digits=[d])["FA_II"]
        after = run.counts((lo, lo + 0.02), digits=[d])["FA_II"]
        assert before == 0, (d, before)
        assert after >= 2, (d, after)
    # the input crosses the threshold only at the lift-off
    thr = run.populations["finger"].params.fa_ii.threshold
    load = run.record.event("loading")
    m = (run.t >= load[0]) & (run.t < lo)
    assert max(fa_ii_input(run, d)[m].max() for d in run.spikes) < thr


def test_sa_i_keeps_firing_through_the_hold(run, result):
    quiet = result["reference"]["steady_hold"]
    assert quiet["rates_hz"]["SA_I"] > 5
    # in every 50 ms bin of the steady hold, per digit
    a, b = quiet["window_s"]
    for d in ("thumb", "finger"):
        for t0 in np.arange(a, b - 0.05, 0.05):
            assert run.counts((t0, t0 + 0.05), digits=[d])["SA_I"] > 5


def test_sa_ii_rises_during_loading(run):
    """Row 3: SA-II codes the load — rate rises during the load phase."""
    a, b = run.record.event("loading")
    third = (b - a) / 3
    early = rate(run, a, a + third, "SA_II")
    late = rate(run, b - third, b, "SA_II")
    assert late > 2 * max(early, 1.0)
    # low during the preload (contact), sustained in the hold
    c0, c1 = run.record.event("contact")
    assert rate(run, c0, c1, "SA_II") < 0.5 * late
    assert rate(run, *ex.steady_hold_window(run), "SA_II") > 5


def test_sa_ii_scales_with_the_load():
    """Row 3: a heavier object (more load, and more grip) → higher SA-II rates in the hold."""
    from dexgrip_ros.core.objects import ObjectSpec

    hold = {}
    for mass in (0.1, 0.3):
        r = ex.simulate_signatures(seed=0, spec=ObjectSpec(mass_kg=mass), slip_perturbation=False)
        w = r.record.event("hold")
        hold[mass] = rate(r, w[0] + 0.05, w[1] - 0.02, "SA_II")
    assert hold[0.3] > 1.3 * hold[0.1] > 0


def test_slip_evokes_fa_i_and_sa_i_bursts(run, result):
    """Rows 4-5: slips evoke FA-I and SA-I bursts (and FA-II for a gross slip)."""
    slip = next(e for e in result["events"] if e["event"] == "slip")
    quiet = result["reference"]["steady_hold"]
    for k in ("FA_I", "SA_I"):
        assert slip["rates_hz"][k] > 2 * max(quiet["rates_hz"][k], 1.0), k
    assert slip["rates_hz"]["FA_I"] > 30
    # burst peak rates (20 ms windows, busiest unit of either digit): up to ~300 imp/s
    a, b = slip["window_s"]
    m = (run.t >= a) & (run.t < b)
    peak = 0.0
    for d, pop in run.populations.items():
        fa = run.spikes[d][m][:, pop.class_slice(FA_I)].astype(float)
        peak = max(peak, max(np.convolve(fa[:, u], np.ones(20), "valid").max()
                             for u in range(fa.shape[1])) / 0.020)
    assert 150 <= peak <= 400  # the rate is capped at 300 imp/s; intervals are jittered
    assert slip["counts"]["FA_II"] >= 1


def test_signature_counts_are_seeded(run):
    again = ex.simulate_signatures(seed=0, record=run.record)
    other = ex.simulate_signatures(seed=1, record=run.record)
    for d in run.spikes:
        assert np.array_equal(again.spikes[d], run.spikes[d])
        assert not np.array_equal(other.spikes[d], run.spikes[d])


def test_figure(run, tmp_path, check_png):
    p = ex.plot_signatures(run, tmp_path / "sig.png")
    check_png(p, 990, 1100, min_ink=0.05)   # 9 x 10 in at 110 dpi, seven panels


# ------------------------------------------------------------- friction signature
def test_fa_i_press_responses_differ_between_frictions_beyond_seed_noise():
    """§5.2: the friction signature survives the encoding (mu = 0.2, 0.5, 1.0)."""
    pytest.importorskip("dexgrip_ros.sim.experiments", reason="simulator experiments missing")
    res = ex.run_press_responses(mus=(0.2, 0.5, 1.0), seeds=(0, 1, 2))["results"]
    by_mu = {}
    for r in res:
        # FA-I spikes of the pad per tenth of the press (the thesis's 10:1 compression)
        feat = np.asarray(r["fa_i_profile"], dtype=float)
        assert feat.shape == (10,) and np.asarray(r["fa_i_line"]).shape == (100, 10)
        by_mu.setdefault(r["mu"], []).append((r["fa_i_total"], feat))
    totals = {mu: np.array([t for t, _ in v]) for mu, v in by_mu.items()}
    mus = sorted(totals)
    noise = max(totals[mu].std(ddof=1) for mu in mus)
    for lo, hi in zip(mus, mus[1:], strict=False):
        gap = totals[hi].mean() - totals[lo].mean()
        assert gap > 5 * max(noise, 1.0), (totals, noise)
        assert totals[hi].min() > totals[lo].max()
    # the whole pattern too: between-mu distances exceed within-mu (seed) distances
    feats = {mu: np.array([f for _, f in v], dtype=float) for mu, v in by_mu.items()}
    within = max(np.linalg.norm(f[i] - f[j]) for f in feats.values()
                 for i in range(len(f)) for j in range(i + 1, len(f)))
    means = {mu: f.mean(axis=0) for mu, f in feats.items()}
    between = min(np.linalg.norm(means[a] - means[b]) for a in mus for b in mus if a < b)
    assert between > within, (between, within)


def test_fa_ii_sees_the_table_contact_transient_only_with_tangential_weights(run):
    """Table 3.1's FA-II weights (normal force only) miss the simulated table
    contact, whose transient is tangential; the default adds tangential weights."""
    from dexgrip_ros.afferents.params import TABLE_3_1, AfferentParams

    orig = AfferentParams().with_class("FA_II", weights=TABLE_3_1["FA_II"])
    r = ex.simulate_signatures(seed=0, record=run.record, params=orig)
    win = around(run, "table_contact", before=0.005, after=0.02)
    assert r.counts(win)["FA_II"] < run.counts(win)["FA_II"]
    pop = run.populations["finger"]
    assert pop.class_slice(FA_II).stop - pop.class_slice(FA_II).start == 1
    # the class slices the counts use hold exactly the units of their class
    for code in (FA_I, SA_I, FA_II, SA_II):
        assert set(pop.unit_class[pop.class_slice(code)].tolist()) == {code}, code


def test_liftoff_sweep_detects_the_default_box_and_reports_the_others():
    """`dexgrip experiment liftoff`: per object, FA-II after lift-off and in loading."""
    from dexgrip_ros.afferents.params import AfferentParams

    res = ex.run_liftoff_sweep(masses=(0.2,), materials=("plastic", "silk"))
    assert res["cases"] == 2 and res["window_s"] == ex.LIFTOFF_WINDOW_S
    for r in res["runs"]:
        assert set(r) >= {"mass_kg", "material", "mu_static", "t_liftoff_s", "fa_ii_after",
                          "fa_ii_loading", "first_spike_latency_s", "detected"}
        # both boxes: FA-II fires on both digits after lift-off, never while loading
        assert min(r["fa_ii_after"].values()) >= 1 and r["fa_ii_loading"] == 0, r
        assert r["detected"] is True
        assert 0.0 <= r["first_spike_latency_s"] < ex.LIFTOFF_WINDOW_S
    assert [r["material"] for r in res["runs"]] == ["plastic", "silk"] and res["detected"] == 2
    # FA-II silenced: the box still lifts off, but nothing signals it
    deaf = AfferentParams().with_class("FA_II", threshold=1e9)
    res = ex.run_liftoff_sweep(masses=(0.2,), materials=("plastic",), params=deaf)
    r = res["runs"][0]
    assert r["t_liftoff_s"] is not None and r["fa_ii_after"] == {"thumb": 0, "finger": 0}
    assert r["detected"] is False and res["detected"] == 0


def test_liftoff_sweep_rejects_unknown_materials():
    from dexgrip_ros.errors import UserError

    with pytest.raises(UserError, match="unknown material 'unobtainium'"):
        ex.run_liftoff_sweep(masses=(0.2,), materials=("unobtainium",))
