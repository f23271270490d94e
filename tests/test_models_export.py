"""The model file (save/load equality, safety, errors) and ONNX export checked against PyTorch."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from phri.errors import PhriInputError
from phri.models import (LSTMClassifier, LSTMFCNClassifier, RawLSTMClassifier, export_onnx, load_model,
                         onnx_max_abs_diff, save_model)
from phri.models.export import FORMAT

SMALL = {
    LSTMClassifier: dict(hidden_size=6, dense_size=5, n_iterations=15),
    RawLSTMClassifier: dict(hidden_size=6, dense_size=5, n_iterations=15, window_normalization="zscore",
                            samples_per_step=2),     # 9 samples: 4 steps of 2, the oldest sample dropped
    LSTMFCNClassifier: dict(hidden_size=4, filters=(6, 8, 6), n_iterations=15),
}




def fitted(cls, n_timesteps=9):
    rng = np.random.default_rng(0)
    X = rng.normal(0, 2, (30, 4, n_timesteps)).astype(np.float32)
    y = np.array(["cut-in", "contact", "grinding"])[rng.integers(0, 3, 30)]
    return cls(**SMALL[cls], device="cpu", n_threads=1).fit(X, y), X


@pytest.mark.parametrize("cls", list(SMALL))
def test_save_load_predicts_the_same(cls, tmp_path):
    clf, X = fitted(cls)
    path = save_model(clf, tmp_path / "m.pt", extra={"window_ms": 5.0, "features": ["mean", "variance"]})
    loaded = load_model(path)
    est = loaded.estimator
    assert type(est) is cls and est.get_params() == clf.get_params()
    assert est.classes_.tolist() == clf.classes_.tolist() and est.classes_.dtype == clf.classes_.dtype
    np.testing.assert_array_equal(est.predict_proba(X), clf.predict_proba(X))
    np.testing.assert_array_equal(est.predict(X), clf.predict(X))
    assert loaded.extra == {"window_ms": 5.0, "features": ["mean", "variance"]}
    assert set(loaded.versions) >= {"phri", "torch", "numpy", "scikit-learn", "python"}
    assert loaded.training["n_iter"] == 15
    # saved again from the loaded copy: same file contents that matter
    again = load_model(save_model(est, tmp_path / "m2.pt")).estimator
    np.testing.assert_array_equal(again.predict_proba(X), clf.predict_proba(X))


def test_model_file_holds_only_plain_data(tmp_path):
    clf, _ = fitted(LSTMClassifier)
    payload = torch.load(save_model(clf, tmp_path / "m.pt"), weights_only=True)   # no pickled code inside
    assert payload["format"] == FORMAT and payload["estimator"] == "LSTMClassifier"


def test_integer_labels_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    X = rng.normal(size=(20, 3, 1))
    y = rng.choice([-1, 4, 9], 20)
    clf = LSTMClassifier(**SMALL[LSTMClassifier], device="cpu").fit(X, y)
    est = load_model(save_model(clf, tmp_path / "m.pt")).estimator
    assert est.classes_.dtype == clf.classes_.dtype and est.predict(X).tolist() == clf.predict(X).tolist()


def test_save_refuses_to_overwrite_and_unfitted(tmp_path):
    clf, _ = fitted(LSTMClassifier)
    path = save_model(clf, tmp_path / "m.pt")
    with pytest.raises(PhriInputError, match="path"):
        save_model(clf, path)
    save_model(clf, path, overwrite=True)
    with pytest.raises(PhriInputError, match="estimator"):
        save_model(LSTMClassifier(), tmp_path / "u.pt")
    with pytest.raises(PhriInputError, match="extra"):
        save_model(clf, tmp_path / "x.pt", extra={"bad": object()})
    assert not (tmp_path / "x.pt").exists()


def test_load_rejects_other_files(tmp_path):
    (tmp_path / "junk.pt").write_bytes(b"not a model")
    with pytest.raises(PhriInputError, match="path"):
        load_model(tmp_path / "junk.pt")
    torch.save({"hello": 1}, tmp_path / "other.pt")
    with pytest.raises(PhriInputError, match="format"):
        load_model(tmp_path / "other.pt")
    with pytest.raises(PhriInputError, match="path"):
        load_model(tmp_path / "missing.pt")


@pytest.mark.parametrize("cls", list(SMALL))
def test_onnx_matches_pytorch(cls, tmp_path, optional_module):
    onnx = optional_module("onnx")
    optional_module("onnxruntime")

    clf, X = fitted(cls)
    path = export_onnx(clf, tmp_path / "m.onnx")
    X_new = np.random.default_rng(5).normal(0, 2, (37, 4, 9)).astype(np.float32)   # another batch size
    assert onnx_max_abs_diff(clf, path, X_new) < 1e-5
    assert onnx_max_abs_diff(clf, path, X_new[:1]) < 1e-5
    meta = {p.key: p.value for p in onnx.load(str(path)).metadata_props}
    assert meta["phri_estimator"] == cls.__name__ and "grinding" in meta["phri_classes"]
