"""aeon's MiniRocket classifier on raw windows (optional extra): the peer of the Table 5 runs.

:class:`MiniRocketClassifier` is aeon's ``MiniRocketClassifier`` step by step: aeon's MiniRocket transform,
the features scaled without centring (``StandardScaler(with_mean=False)``), a ridge classifier with its
penalty chosen by cross-validation (``RidgeClassifierCV(alphas=logspace(-3, 3, 10))``), and one-hot class
probabilities from its decision (a ridge gives no probabilities). What it learns is plain arrays (the
transform's ``parameters``: channels per combination, channel indices, dilations, features per dilation,
biases; the scale; the ridge's coefficients and intercepts), so the model file stores it without pickle
(:class:`~phri.models.persistence.ArraysStore`) and a loaded one rebuilds the transform from them.

aeon is imported lazily: :func:`aeon_available` says whether it is importable and the experiments skip the
MiniRocket cells cleanly when it is not (``pip install aeon``; it pins its own numpy/numba, so we install
it in a separate environment, see docs/experiments.md).

Examples
--------
>>> clf = MiniRocketClassifier(n_kernels=84)
>>> clf.get_params()["n_kernels"], sorted(ARRAYS)
(84, ['biases', 'channel_indices', 'coef', 'dilations', 'intercept', 'n_channels_per_combination', 'n_features_per_dilation', 'scale'])
"""

from __future__ import annotations

import importlib.util
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin

from phri.errors import MissingExtraError, PhriInputError, check_fitted

__all__ = ["ARRAYS", "MiniRocketClassifier", "aeon_available", "aeon_version", "minirocket"]

#: The transform's ``parameters`` tuple, in aeon's order, by name.
TRANSFORM_ARRAYS = ("n_channels_per_combination", "channel_indices", "dilations", "n_features_per_dilation", "biases")
#: Every array a fitted :class:`MiniRocketClassifier` is made of (what :meth:`MiniRocketClassifier.arrays_` gives).
ARRAYS = (*TRANSFORM_ARRAYS, "scale", "coef", "intercept")


def aeon_available() -> bool:
    """True when ``aeon`` can be imported."""
    return importlib.util.find_spec("aeon") is not None


def aeon_version() -> str | None:
    if not aeon_available():
        return None
    import aeon

    return str(aeon.__version__)


def _minirocket_transform(params: dict[str, Any]):
    if not aeon_available():
        raise MissingExtraError("aeon", "the minirocket model kind")
    from aeon.transformations.collection.convolution_based import MiniRocket

    return MiniRocket(n_kernels=params["n_kernels"], max_dilations_per_kernel=params["max_dilations_per_kernel"],
                      n_jobs=params["n_jobs"], random_state=params["random_state"])


class MiniRocketClassifier(ClassifierMixin, BaseEstimator):
    """aeon's MiniRocket transform, scaled features and a cross-validated ridge, for windows ``(n, c, T)``.

    Parameters
    ----------
    n_kernels : features of the transform (a multiple of 84; aeon rounds)
    max_dilations_per_kernel : as aeon's
    random_state : seed of the transform's channel choice and bias samples
    n_jobs : numba threads of the transform (aeon sets them for each call, and back after)

    Examples
    --------
    >>> MiniRocketClassifier(n_kernels=168).n_kernels
    168
    """

    def __init__(self, *, n_kernels: int = 10_000, max_dilations_per_kernel: int = 32, random_state: int | None = 0,
                 n_jobs: int = 1):
        self.n_kernels = n_kernels
        self.max_dilations_per_kernel = max_dilations_per_kernel
        self.random_state = random_state
        self.n_jobs = n_jobs

    def fit(self, X, y) -> MiniRocketClassifier:
        from sklearn.linear_model import RidgeClassifierCV
        from sklearn.preprocessing import StandardScaler

        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 3:
            raise PhriInputError("X", f"array of shape {X.shape}", "windows (n_windows, n_channels, n_timesteps)")
        transform = _minirocket_transform(self.get_params()).fit(X)
        features = transform.transform(X)
        scaler = StandardScaler(with_mean=False).fit(features)
        ridge = RidgeClassifierCV(alphas=np.logspace(-3, 3, 10)).fit(scaler.transform(features), y)
        self._transform_ = transform
        self.transform_parameters_ = tuple(np.asarray(a) for a in transform.parameters)
        # kept in the dtypes scikit-learn made them in, so a prediction computes what the pipeline did
        self.scale_, self.coef_, self.intercept_ = scaler.scale_, ridge.coef_, np.atleast_1d(ridge.intercept_)
        self.alpha_ = float(ridge.alpha_)
        self.classes_ = ridge.classes_
        self.n_channels_in_, self.n_timesteps_in_ = int(X.shape[1]), int(X.shape[2])
        self.n_features_in_ = self.n_channels_in_
        return self

    def _transform(self):
        """aeon's transform with the fitted parameters (rebuilt once after a load: the file holds only arrays)."""
        transform = getattr(self, "_transform_", None)
        if transform is None:
            from aeon.utils.validation import check_n_jobs

            transform = _minirocket_transform(self.get_params())
            # the fitted state of aeon's MiniRocket (aeon 1.x): its parameters tuple, the jobs and the fitted flag
            transform.parameters = tuple(self.transform_parameters_)
            transform.n_kernels_ = max(84, int(self.n_kernels))
            transform._n_jobs = check_n_jobs(self.n_jobs)
            transform.is_fitted = True
            self._transform_ = transform
        return transform

    def decision_function(self, X) -> np.ndarray:
        """The ridge's decision per window: ``(n,)`` for two classes, else ``(n, n_classes)``."""
        check_fitted(self, "coef_")
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 3 or X.shape[1:] != (self.n_channels_in_, self.n_timesteps_in_):
            raise PhriInputError("X", f"array of shape {X.shape}", f"windows (n, {self.n_channels_in_}, "
                                 f"{self.n_timesteps_in_}) as in fit")
        features = self._transform().transform(X)
        features /= self.scale_                          # StandardScaler(with_mean=False).transform, in place
        scores = features @ np.atleast_2d(self.coef_).T + self.intercept_     # (n, 1) for two classes
        return scores[:, 0] if scores.shape[1] == 1 else scores

    def predict(self, X) -> np.ndarray:
        scores = self.decision_function(X)
        best = (scores > 0).astype(int) if scores.ndim == 1 else np.argmax(scores, axis=1)
        return self.classes_[best]

    def predict_proba(self, X) -> np.ndarray:
        """One-hot on the predicted class, as aeon's classifier gives (a ridge has no probabilities)."""
        predicted = self.predict(X)
        return (predicted[:, None] == self.classes_[None, :]).astype(np.float64)

    # -- the model file's arrays store (phri.models.persistence.ArraysStore) ----------------------------------
    def arrays_(self) -> dict[str, np.ndarray]:
        """What the fitted classifier is made of, as named arrays (:data:`ARRAYS`)."""
        check_fitted(self, "coef_")
        return {**dict(zip(TRANSFORM_ARRAYS, self.transform_parameters_)), "scale": self.scale_, "coef": self.coef_,
                "intercept": self.intercept_, "shape_in": np.array([self.n_channels_in_, self.n_timesteps_in_])}

    def set_arrays_(self, arrays: dict[str, np.ndarray]) -> MiniRocketClassifier:
        """The fitted state from :meth:`arrays_`'s arrays (the classes are set by the store)."""
        missing = [name for name in (*ARRAYS, "shape_in") if name not in arrays]
        if missing:
            raise PhriInputError("arrays", sorted(arrays), f"MiniRocket's arrays {list(ARRAYS)} (missing {missing})")
        self.transform_parameters_ = tuple(np.asarray(arrays[name]) for name in TRANSFORM_ARRAYS)
        self.scale_, self.coef_, self.intercept_ = (np.asarray(arrays[k]) for k in ("scale", "coef", "intercept"))
        self.n_channels_in_, self.n_timesteps_in_ = (int(v) for v in arrays["shape_in"])
        self.n_features_in_ = self.n_channels_in_
        self._transform_ = None
        return self


def minirocket(*, random_state: int | None = 0, n_jobs: int = 1, **params) -> MiniRocketClassifier:
    """A :class:`MiniRocketClassifier` (kept for code that called the factory)."""
    return MiniRocketClassifier(random_state=random_state, n_jobs=n_jobs, **params)
