"""scikit-learn estimators over the JAX kernels: ``XMeans``.

They follow the estimator API (``get_params``/``set_params`` from the constructor's
arguments, validation with ``sklearn.utils.validation``, fitted attributes ending in ``_``,
``random_state``) so that pipelines, ``clone`` and ``check_estimator`` work. Work is done
in float32 on JAX's default device; attributes are NumPy arrays.
"""

from __future__ import annotations

import jax
import numpy as np
from sklearn.base import BaseEstimator, ClusterMixin, TransformerMixin
from sklearn.utils import check_random_state
from sklearn.utils.validation import _check_sample_weight, check_is_fitted, validate_data

from kernels.xmeans import CRITERIA, xmeans


def _key(random_state) -> jax.Array:
    seed = check_random_state(random_state).randint(np.iinfo(np.int32).max)
    return jax.random.key(int(seed))


class XMeans(ClusterMixin, TransformerMixin, BaseEstimator):
    """X-means clustering: k-means that picks the number of clusters (kernels.xmeans).

    Parameters:
      kmax: the largest number of clusters.
      kmin: clusters to start from.
      criterion: "bic" (higher is better) or "mndl" (lower is better).
      tol: Lloyd tolerance relative to the mean feature variance (as in KMeans).
      max_iter: Lloyd iterations per k-means run.
      full_search: go on splitting to kmax and keep the best-scoring model (see xmeans).
      random_state: int, RandomState or None, as everywhere in scikit-learn.

    Attributes:
      cluster_centers_: (n_clusters_, n_features) centres.
      labels_: (n_samples,) index into cluster_centers_ of each training point.
      n_clusters_: clusters found.
      inertia_: weighted squared distance of training points to their centres.
      n_iter_: improve-structure rounds run.
    """

    def __init__(
        self,
        kmax: int = 20,
        kmin: int = 1,
        criterion: str = "bic",
        tol: float = 1e-4,
        max_iter: int = 300,
        full_search: bool = True,
        random_state=None,
    ):
        self.kmax = kmax
        self.kmin = kmin
        self.criterion = criterion
        self.tol = tol
        self.max_iter = max_iter
        self.full_search = full_search
        self.random_state = random_state

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.transformer_tags.preserves_dtype = ["float64", "float32"]  # as KMeans
        return tags

    def _check_params(self) -> None:
        for name in ("kmax", "kmin", "max_iter"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if self.kmin > self.kmax:
            raise ValueError(f"kmin ({self.kmin}) must be <= kmax ({self.kmax})")
        if self.criterion not in CRITERIA:
            raise ValueError(f"criterion must be one of {CRITERIA}, got {self.criterion!r}")
        if not self.tol >= 0:
            raise ValueError(f"tol must be >= 0, got {self.tol!r}")

    def fit(self, X, y=None, sample_weight=None):
        """Cluster X (n_samples, n_features); y is ignored."""
        self._check_params()
        X = validate_data(self, X, dtype=[np.float64, np.float32])
        w = _check_sample_weight(sample_weight, X, dtype=np.float32)
        r = xmeans(
            X.astype(np.float32),
            _key(self.random_state),
            kmax=int(self.kmax),
            kmin=int(self.kmin),
            criterion=self.criterion,
            weights=w,
            tol=float(self.tol),
            max_iter=int(self.max_iter),
            full_search=bool(self.full_search),
        )
        active = np.asarray(r.active)
        slots = np.flatnonzero(active)
        compact = np.full(len(active), -1, np.int64)
        compact[slots] = np.arange(len(slots))
        self.cluster_centers_ = np.asarray(r.centers, np.float64)[slots].astype(X.dtype)
        self.labels_ = compact[np.asarray(r.labels)]
        self.n_clusters_ = len(slots)
        self.inertia_ = float(r.inertia)
        self.n_iter_ = int(r.n_rounds)
        return self

    def _sq_distances(self, X) -> np.ndarray:
        check_is_fitted(self)
        X = validate_data(self, X, dtype=[np.float64, np.float32], reset=False)
        x, c = X.astype(np.float64), self.cluster_centers_.astype(np.float64)
        d = (x**2).sum(1)[:, None] - 2 * x @ c.T + (c**2).sum(1)[None, :]
        return np.maximum(d, 0.0), X.dtype

    def predict(self, X):
        """Index of the nearest centre for each row of X."""
        d, _ = self._sq_distances(X)
        return np.argmin(d, axis=1)

    def transform(self, X):
        """(n_samples, n_clusters_) Euclidean distances to the centres, as KMeans gives."""
        d, dtype = self._sq_distances(X)
        return np.sqrt(d).astype(dtype)
