"""Train and eval end to end on a small seeded set, the committed models, the CLI."""

import argparse
import json

import numpy as np
import pytest

from dexgrip_ros.errors import UserError
from dexgrip_ros.estimation import datasets as D
from dexgrip_ros.estimation import pipeline as P
from dexgrip_ros.estimation.cli import register_commands, register_experiments
from dexgrip_ros.estimation.models import ModelFileError
from dexgrip_ros.estimation.training import TrainConfig


def run(argv, capsys):
    parser = argparse.ArgumentParser(prog="dexgrip")
    sub = parser.add_subparsers(dest="command", required=True)
    register_commands(sub)
    register_experiments(sub.add_parser("experiment").add_subparsers(dest="name",
                                                                      required=True))
    args = parser.parse_args(argv)
    rc = args.func(args)
    return rc, capsys.readouterr().out


@pytest.mark.parametrize("task,protocol", [("friction", "thesis"),
                                           ("friction", "thesis-rings"),
                                           ("friction", "thesis-rings-slow"),
                                           ("friction", "grasp"),
                                           ("slip", "thesis"),
                                           ("slip", "thesis-forces")])
def test_committed_models_reproduce_committed_metrics(task, protocol):
    res = P.check_committed(task, protocol)
    for split in ("trial", "pattern"):
        got, want = res[split], res[split]["committed"]
        for k in ("mae", "mse", "r", "slope", "intercept", "n"):
            assert got[k] == pytest.approx(want[k], rel=1e-9, abs=1e-12), (split, k)


def test_committed_metrics_match_the_model_metadata():
    doc = json.loads(P.model_paths("friction", "thesis")["metrics"].read_text())
    assert doc["dataset"]["params"] == D.default_params("friction", "thesis")
    assert doc["splits"]["trial"]["test"]["n"] == doc["splits"]["trial"]["test_trials"]


def test_train_then_eval_small_friction(tmp_path, capsys):
    params = D.default_params("friction")
    params.update(mu=[0.1, 1.0, 0.1], seeds=[0, 1, 2, 3])
    doc = P.train_task("friction", "thesis", tmp_path / "models",
                       TrainConfig(l2=3e-3, restarts=1), jobs=1, params=params,
                       cache=tmp_path / "cache")
    tr = doc["splits"]["trial"]
    assert tr["train"]["n"] == 16 and tr["test"]["n"] == 4 and tr["test_trials"] == 4
    assert tr["train"]["r"] > 0.9          # the press carries mu
    ev, panels = P.evaluate_task("friction", "thesis", tmp_path / "models", jobs=1,
                                 cache=tmp_path / "cache", params=params, cached_only=True)
    for split in ("trial", "pattern"):
        assert ev["splits"][split]["mae"] == pytest.approx(doc["splits"][split]["test"]["mae"])
    assert ev["mae"] == ev["splits"]["trial"]["mae"]
    # the committed test set of the run matches its metrics
    res = P.check_committed("friction", "thesis", tmp_path / "models")
    assert res["trial"]["mae"] == pytest.approx(res["trial"]["committed"]["mae"])
    # a model made for other features is refused, with one line
    other = dict(params, compression=20)
    with pytest.raises(ModelFileError, match="expects 100 inputs"):
        P.load_checked(P.model_paths("friction", "thesis", tmp_path / "models")["trial"],
                       "friction", other, 50)


def test_small_rings_trial_split_holds_out_whole_trials_and_reads_mu(tmp_path):
    """thesis-rings end to end on a small grid (65 presses, seconds): the trial split's
    test trials share neither mu nor seed with training, and the features carry mu.

    Fails if the split leaks or drops trials, or if the features lose mu (measured:
    test MAE 0.009 over mu 0.1-0.7, where no FA-I ring saturates).
    """
    params = D.default_params("friction", "thesis-rings")
    params.update(mu=[0.1, 0.7, 0.05], seeds=[0, 1, 2, 3, 4])
    cache = tmp_path / "cache"
    doc = P.train_task("friction", "thesis-rings", tmp_path / "models",
                       TrainConfig(l2=1e-3, restarts=1), jobs=1, params=params, cache=cache)
    tr = doc["splits"]["trial"]
    held = tr["test_mu"]
    assert tr["test"]["n"] == tr["test_trials"] == 4 and len(held) == 2
    assert tr["train"]["n"] == 11 * 3            # neither a held-out mu nor seed 3, 4
    assert 0.1 < min(held) and max(held) < 0.7   # never an end of the range
    assert tr["test"]["mae"] < 0.04 and tr["train"]["r"] > 0.99
    ds = D.get(params, cache, regenerate=False)
    from dexgrip_ros.estimation.evaluation import split_masks

    trm, tem = split_masks(ds, "trial", P.SPLIT_SEED)
    assert not set(ds.pattern_mu()[trm]) & set(ds.pattern_mu()[tem])
    assert set(ds.pattern_seed()[tem]) == {3, 4} and not set(ds.pattern_seed()[trm]) & {3, 4}
    ev, _ = P.evaluate_task("friction", "thesis-rings", tmp_path / "models", cache=cache,
                            params=params, cached_only=True)
    assert [r["mu"] for r in ev["per_mu"]] == pytest.approx(held)
    assert all(r["n"] == 2 for r in ev["per_mu"])
    assert ev["mae"] == pytest.approx(np.mean([r["mae"] for r in ev["per_mu"]]))


def test_eval_fresh_trials_json(capsys, tmp_path):
    rc, out = run(["eval", "friction", "--mu-values", "0.123,0.877", "--seed", "99",
                   "--jobs", "1", "--cache-dir", str(tmp_path), "--json",
                   "--plot", str(tmp_path / "fresh.png")], capsys)
    d = json.loads(out)
    assert rc == 0 and d["n"] == 2 and d["mu_values"] == [0.123, 0.877] and d["seed"] == 99
    assert {"mae", "mse", "r", "slope", "intercept"} <= set(d)
    lo, hi = (r["mean_output"] for r in d["per_mu"])
    assert lo < 0.4 < 0.6 < hi
    assert (tmp_path / "fresh.png").stat().st_size > 1000


def test_eval_errors_are_user_errors(tmp_path, capsys):
    with pytest.raises(UserError, match="not found"):
        run(["eval", "slip", "--cached-only", "--cache-dir", str(tmp_path)], capsys)
    with pytest.raises(UserError, match="--seed goes with --mu-values"):
        run(["eval", "slip", "--seed", "3"], capsys)
    with pytest.raises(UserError, match="outside"):
        run(["eval", "friction", "--mu-values", "2.5"], capsys)
    empty = tmp_path / "models"
    empty.mkdir()
    with pytest.raises(ModelFileError, match="not found"):
        run(["eval", "friction", "--mu-values", "0.5", "--models-dir", str(empty),
             "--jobs", "1", "--cache-dir", str(tmp_path)], capsys)
    (empty / "friction-thesis.pt").write_bytes(b"garbage")
    with pytest.raises(ModelFileError, match="corrupt"):
        run(["eval", "friction", "--mu-values", "0.5", "--models-dir", str(empty),
             "--jobs", "1", "--cache-dir", str(tmp_path)], capsys)


def test_slip_histogram_from_a_cached_set(tmp_path, capsys, monkeypatch):
    p = D.default_params("slip")
    fake = D.Dataset(np.zeros((5, 38), np.float32),
                     np.array([0, 0, 0.2, 0.4, 1.0], np.float32), np.zeros(5, np.int32),
                     {"mu": np.array([0.5]), "seed": np.array([0]),
                      "object": np.array(["box"]), "protocol": np.array(["thesis"])},
                     p, {}, D.feature_names(p))
    D.save(fake, tmp_path / f"{D.cache_name(p)}.npz")
    rc, out = run(["experiment", "slip-histogram", "--cache-dir", str(tmp_path), "--json",
                   "--plot", str(tmp_path / "h.png")], capsys)
    d = json.loads(out)
    assert d["counts"] == [2, 0, 1, 0, 1, 0, 0, 0, 0, 0, 1]
    assert d["share_100pct"] == pytest.approx(0.2)
    assert (tmp_path / "h.png").stat().st_size > 1000


@pytest.mark.parametrize("protocol", ["thesis", "thesis-rings", "thesis-rings-slow"])
def test_committed_friction_test_set_is_what_the_code_generates(protocol):
    """Re-simulate two committed test trials: the simulator and afferents still make them.

    Tolerant to a few spikes (a re-ordered float sum may move a threshold crossing), not
    to a changed press or feature.
    """
    path = P.model_paths("friction", protocol)["testset"]
    params = D.default_params("friction", protocol)
    with np.load(path, allow_pickle=False) as z:
        X, mu, seed = z["X_trial"], z["mu_trial"], z["seed_trial"]
    for k in (0, len(mu) - 1):
        x = D.friction_trial(params, float(mu[k]), int(seed[k]))["X"][0]
        assert np.abs(x - X[k]).sum() <= 0.02 * X[k].sum(), (mu[k], seed[k])


@pytest.mark.parametrize("args", [
    ["train", "slip", "--protocol", "thesis-rings"],
    ["eval", "friction", "--protocol", "thesis-forces", "--cached-only"],
    ["eval", "friction", "--mu-values", "0.2,abc"],
    ["eval", "slip", "--cached-only", "--cache-dir", "/nonexistent/dexgrip-cache"],
    ["train", "friction", "--jobs", "0"],
    ["experiment", "slip-histogram", "--cache-dir", "/proc/dexgrip-unwritable"],
])
def test_command_line_errors_are_one_line(args):
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "dexgrip_ros.cli", *args],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
