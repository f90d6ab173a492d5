"""Model files are tensors only: round trip, refusals with one-line errors."""

import os
import pickle

import numpy as np
import pytest
import torch

from dexgrip_ros.estimation.models import (
    MLP,
    ModelFileError,
    check_inputs,
    load_model,
    save_model,
)
from dexgrip_ros.estimation.training import TrainConfig, train


def _model(n=5, output="linear"):
    torch.manual_seed(0)
    return MLP(n, 3, output, np.arange(n, dtype=float), np.full(n, 2.0))


def test_round_trip(tmp_path):
    m = _model(output="logistic")
    path = save_model(m, tmp_path / "m.pt", {"task": "slip", "features": {"a": 1}})
    m2, meta = load_model(path)
    X = np.random.default_rng(0).normal(size=(7, 5))
    np.testing.assert_array_equal(m.predict(X), m2.predict(X))
    assert meta["n_inputs"] == 5 and meta["output"] == "logistic" and meta["task"] == "slip"
    check_inputs(meta, path, "slip", {"a": 1}, 5)
    with pytest.raises(ModelFileError, match="expects 5 inputs"):
        check_inputs(meta, path, "slip", {"a": 1}, 38)
    with pytest.raises(ModelFileError, match="other input features"):
        check_inputs(meta, path, "slip", {"a": 2}, 5)
    with pytest.raises(ModelFileError, match="a slip model"):
        check_inputs(meta, path, "friction", {"a": 1}, 5)


class _Evil:
    def __reduce__(self):
        return (os.system, ("touch /tmp/dexgrip-evil-pickle-ran",))


def test_pickle_carrying_code_is_refused(tmp_path):
    marker = "/tmp/dexgrip-evil-pickle-ran"
    if os.path.exists(marker):
        os.remove(marker)
    path = tmp_path / "evil.pt"
    torch.save({"format": "dexgrip-mlp-v1", "payload": _Evil()}, path)
    with pytest.raises(ModelFileError, match="refused, it carries code.*posix.system"):
        load_model(path)
    assert not os.path.exists(marker)
    raw = tmp_path / "raw.pt"
    raw.write_bytes(pickle.dumps(_Evil()))
    with pytest.raises(ModelFileError):
        load_model(raw)
    assert not os.path.exists(marker)


def test_corrupt_missing_and_malformed(tmp_path):
    with pytest.raises(ModelFileError, match="not found"):
        load_model(tmp_path / "none.pt")
    path = save_model(_model(), tmp_path / "m.pt", {"task": "friction"})
    data = path.read_bytes()
    (tmp_path / "cut.pt").write_bytes(data[: len(data) // 2])
    with pytest.raises(ModelFileError, match="corrupt"):
        load_model(tmp_path / "cut.pt")
    blob = torch.load(path, weights_only=True)
    blob["tensors"]["w1"] = torch.zeros(3, 4, dtype=torch.float64)
    torch.save(blob, tmp_path / "shape.pt")
    with pytest.raises(ModelFileError, match="w1"):
        load_model(tmp_path / "shape.pt")
    blob = torch.load(path, weights_only=True)
    blob["tensors"]["x_std"] = torch.zeros(5, dtype=torch.float64)
    torch.save(blob, tmp_path / "norm.pt")
    with pytest.raises(ModelFileError, match="x_std"):
        load_model(tmp_path / "norm.pt")
    torch.save({"format": "something-else"}, tmp_path / "other.pt")
    with pytest.raises(ModelFileError, match="not a dexgrip-mlp-v1"):
        load_model(tmp_path / "other.pt")


def test_lbfgs_fits_a_teacher_network_deterministically():
    rng = np.random.default_rng(1)
    X = rng.normal(3.0, 2.0, size=(200, 6))
    teacher = MLP(6, 3, "logistic", X.mean(0), X.std(0))
    y = teacher.predict(X)
    cfg = TrainConfig(l2=0.0, restarts=1, max_iter=800, seed=3)
    m1, rep = train(X, y, "logistic", cfg)
    m2, _ = train(X, y, "logistic", cfg)
    np.testing.assert_array_equal(m1.predict(X), m2.predict(X))
    assert np.mean(np.abs(m1.predict(X) - y)) < 2e-3
    np.testing.assert_allclose(m1.x_mean.numpy(), X.mean(0))   # normalisation stored
    assert rep["n_train"] == 200


def test_a_deeper_network_round_trips_and_the_numpy_pass_matches_torch(tmp_path):
    from dexgrip_ros.estimation.inference import _NumpyMLP
    from dexgrip_ros.estimation.modelfile import read_weights

    torch.manual_seed(1)
    m = MLP(5, [7, 4], "logistic", np.arange(5, dtype=float), np.full(5, 2.0))
    assert m.widths == [7, 4] and sorted(m.tensors()) == sorted(
        ["x_mean", "x_std", "w1", "b1", "w2", "b2", "w3", "b3"])
    path = save_model(m, tmp_path / "deep.pt", {"task": "slip"})
    m2, meta = load_model(path)
    assert meta["hidden"] == [7, 4] and m2.widths == [7, 4]
    X = np.random.default_rng(0).normal(size=(9, 5))
    np.testing.assert_array_equal(m.predict(X), m2.predict(X))
    w, _ = read_weights(path)
    net = _NumpyMLP(w)
    np.testing.assert_allclose([net(x) for x in X], m.predict(X), rtol=1e-12, atol=1e-14)
    # a layer left out, a width that does not match its tensors, a hostile width
    blob = torch.load(path, weights_only=True)
    del blob["tensors"]["w3"], blob["tensors"]["b3"]
    torch.save(blob, tmp_path / "short.pt")
    with pytest.raises(ModelFileError, match="malformed.*tensors: expected"):
        load_model(tmp_path / "short.pt")
    import json

    for hidden in ([7, 5], [7, 0], 10 ** 9, [], "7"):
        blob = torch.load(path, weights_only=True)
        blob["meta"] = json.dumps({**json.loads(blob["meta"]), "hidden": hidden})
        torch.save(blob, tmp_path / "bad.pt")
        with pytest.raises(ModelFileError, match="malformed"):
            load_model(tmp_path / "bad.pt")


def test_adam_fits_a_teacher_network_deterministically():
    rng = np.random.default_rng(2)
    X = rng.normal(1.0, 3.0, size=(600, 6))
    torch.manual_seed(5)
    teacher = MLP(6, [5, 4], "logistic", X.mean(0), X.std(0))
    with torch.no_grad():
        for layer in teacher.linears():
            layer.weight.mul_(4.0)              # a target that varies (0.01 to 0.99)
    y = teacher.predict(X)
    assert np.ptp(y) > 0.5
    cfg = TrainConfig(hidden=(8, 8), l2=0.0, restarts=1, optimizer="adam", epochs=150,
                      batch=64, lr=1e-2, dtype="float32", seed=4)
    m1, rep = train(X, y, "logistic", cfg)
    m2, _ = train(X, y, "logistic", cfg)
    np.testing.assert_array_equal(m1.predict(X), m2.predict(X))
    assert m1.widths == [8, 8] and m1.x_mean.dtype == torch.float64   # used in float64
    start = np.mean(np.abs(y - y.mean()))
    assert np.mean(np.abs(m1.predict(X) - y)) < 0.15 * start
    assert rep["config"]["hidden"] == [8, 8]
    with pytest.raises(ValueError, match="optimizer"):
        TrainConfig(optimizer="sgd")
