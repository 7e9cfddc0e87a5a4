"""scikit-learn estimators over the JAX kernels: ``XMeans``, ``EM``, ``SVC``, ``SVR``.

They follow the estimator API (``get_params``/``set_params`` from the constructor's
arguments, validation with ``sklearn.utils.validation``, fitted attributes ending in ``_``,
``random_state``) so that pipelines, ``clone`` and ``check_estimator`` work. Work is done
on JAX's default device, in float32 for XMeans, float64 for EM (as Weka) and in ``dtype``
(float64 by default) for SVC and SVR; attributes are NumPy arrays.
"""

from __future__ import annotations

import numbers
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import scipy.sparse as sp
from scipy.special import logsumexp
from sklearn.base import (
    BaseEstimator,
    ClassifierMixin,
    ClusterMixin,
    RegressorMixin,
    TransformerMixin,
)
from sklearn.exceptions import ConvergenceWarning
from sklearn.utils import check_random_state
from sklearn.utils.class_weight import compute_class_weight
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import _check_sample_weight, check_is_fitted, validate_data

from kernels.svm import KERNELS, class_pairs, kernel_matrix, smo_svc_ovo, smo_svr
from kernels.xmeans import CRITERIA, xmeans


def _key(random_state) -> jax.Array:
    seed = check_random_state(random_state).randint(np.iinfo(np.int32).max)
    return jax.random.key(int(seed))


class XMeans(ClusterMixin, TransformerMixin, BaseEstimator):
    """X-means clustering: k-means that picks the number of clusters (kernels.xmeans).

    Parameters:
      kmax: the largest number of clusters.
      kmin: clusters to start from.
      criterion: "bic", "bic_pyclustering" (higher is better), "mndl" (lower is better)
        or "weka" (Weka's XMeans, kernels/xmeans_weka.py).
      tol: Lloyd tolerance relative to the mean feature variance (as in KMeans).
      max_iter: Lloyd iterations per k-means run.
      full_search: go on splitting to kmax and keep the best-scoring model (see xmeans).
      n_init: restarts, the best whole-model score kept.
      max_rounds: "weka" only: improve-structure rounds at most (Weka's -I).
      weka_seed: "weka" only: replay Weka's java.util.Random(weka_seed) draws (None: draw
        from random_state).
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
        n_init: int = 1,
        max_rounds: int = 1,
        weka_seed: int | None = None,
        random_state=None,
    ):
        self.kmax = kmax
        self.kmin = kmin
        self.criterion = criterion
        self.tol = tol
        self.max_iter = max_iter
        self.full_search = full_search
        self.n_init = n_init
        self.max_rounds = max_rounds
        self.weka_seed = weka_seed
        self.random_state = random_state

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.transformer_tags.preserves_dtype = ["float64", "float32"]  # as KMeans
        return tags

    def _check_params(self) -> None:
        for name in ("kmax", "kmin", "max_iter", "n_init", "max_rounds"):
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
        weka = (
            {"max_rounds": int(self.max_rounds), "weka_seed": self.weka_seed}
            if self.criterion == "weka"
            else {}
        )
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
            n_init=int(self.n_init),
            **weka,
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


class EM(ClusterMixin, BaseEstimator):
    """A mixture of diagonal Gaussians by EM, k by Weka's cross-validation (kernels.em).

    Parameters:
      n_clusters: None (k by 10-fold cross-validation, Weka's -N -1) or k.
      kmax: the largest k tried.
      max_iter: EM iterations at most; min_std: the floor of a standard deviation.
      random_state: int, RandomState or None.

    Attributes:
      means_, stds_: (n_clusters_, n_features); weights_: (n_clusters_,) priors.
      labels_: (n_samples,) most probable component of each training point.
      n_clusters_: components; cv_loglik_: (kmax,) held-out log-likelihood per point of
        each k tried (NaN where not tried); n_iter_: EM iterations of the final fit.
    """

    def __init__(
        self,
        n_clusters: int | None = None,
        kmax: int = 20,
        max_iter: int = 100,
        min_std: float = 1e-6,
        random_state=None,
    ):
        self.n_clusters = n_clusters
        self.kmax = kmax
        self.max_iter = max_iter
        self.min_std = min_std
        self.random_state = random_state

    def _check_params(self) -> None:
        for name in ("kmax", "max_iter"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        k = self.n_clusters
        if k is not None and (
            isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 1 <= k <= self.kmax
        ):
            raise ValueError(f"n_clusters must be None or in 1..kmax ({self.kmax}), got {k!r}")
        if not self.min_std > 0:
            raise ValueError(f"min_std must be > 0, got {self.min_std!r}")

    def fit(self, X, y=None, sample_weight=None):
        """Fit on X (n_samples, n_features); y is ignored."""
        from kernels.em import em

        self._check_params()
        X = validate_data(self, X, dtype=[np.float64, np.float32])
        w = _check_sample_weight(sample_weight, X, dtype=np.float64)
        k = None if self.n_clusters is None else int(self.n_clusters)
        n = int((w > 0).sum())
        r = em(X, _key(self.random_state), n_clusters=k if k is None else min(k, n),
               kmax=int(self.kmax), weights=w, max_iter=int(self.max_iter),
               min_std=float(self.min_std))  # fmt: skip
        slots = np.flatnonzero(np.asarray(r.active))
        self.means_ = np.asarray(r.means, np.float64)[slots]
        self.stds_ = np.asarray(r.stds, np.float64)[slots]
        self.weights_ = np.asarray(r.priors, np.float64)[slots]
        self.n_clusters_ = len(slots)
        self.labels_ = np.asarray(r.labels, np.int64)
        self.cv_loglik_ = np.asarray(r.cv_loglik, np.float64)
        self.n_iter_ = int(r.n_iter)
        return self

    def _log_joint(self, X) -> np.ndarray:
        """(n_samples, n_clusters_) log prior + log density (kernels.em.log_density)."""
        from kernels.em import log_density

        check_is_fitted(self)
        X = validate_data(self, X, dtype=[np.float64, np.float32], reset=False)
        with jax.enable_x64(True):
            fitted = (jnp.asarray(a, jnp.float64) for a in (X, self.means_, self.stds_))
            lj = log_density(*fitted, jnp.asarray(self.weights_), jnp.ones(self.n_clusters_, bool))
            return np.asarray(lj)

    def predict(self, X):
        """The most probable component of each row of X."""
        return np.argmax(self._log_joint(X), axis=1)

    def predict_proba(self, X):
        """(n_samples, n_clusters_) posterior of each component."""
        lj = self._log_joint(X)
        return np.exp(lj - logsumexp(lj, axis=1, keepdims=True))

    def score_samples(self, X):
        """(n_samples,) log-likelihood of each row."""
        return logsumexp(self._log_joint(X), axis=1)

    def score(self, X, y=None):
        """Mean log-likelihood per row (what the cross-validation compares)."""
        return float(self.score_samples(X).mean())


# ----------------------------------------------------------------------------------------
# Support vector machines


NO_ITERATION_LIMIT = 100_000_000  # what max_iter=-1 (scikit-learn's "no limit") becomes


def _bucket(n: int) -> int:
    """The padded problem size for n samples: n rounded up to a multiple of 2^(floor(log2 n)
    - 3) (at least 8), so fits of nearby sizes share one compiled solver and padding wastes
    at most 1/8."""
    step = max(8, 1 << max(0, n.bit_length() - 4))
    return -(-n // step) * step


def _padded(X: np.ndarray, *rows: np.ndarray):
    """X (N, D) and per-sample arrays zero-padded to _bucket(N), plus the (N_pad,) mask."""
    n = len(X)
    pad = _bucket(n) - n
    mask = np.r_[np.ones(n, bool), np.zeros(pad, bool)]
    out = [np.concatenate([a, np.zeros((pad, *a.shape[1:]), a.dtype)]) for a in (X, *rows)]
    return (*out, mask)


def _np_kernel(kernel: str, A: np.ndarray, B: np.ndarray, gamma: float) -> np.ndarray:
    """The kernel in float64 NumPy, for predictions: a row's value does not depend on the
    batch it comes in (scikit-learn checks this), as a float32 device kernel's might."""
    if kernel == "linear":
        return A @ B.T
    d = (A * A).sum(1)[:, None] - 2.0 * A @ B.T + (B * B).sum(1)[None, :]
    return np.exp(-gamma * np.maximum(d, 0.0))


class _BaseSVM(BaseEstimator):
    """Parameter checks, input validation and kernels shared by SVC and SVR."""

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.sparse = True  # densified: the solver works on the full kernel
        return tags

    def _check_params(self) -> None:
        if self.kernel not in KERNELS:
            raise ValueError(f"kernel must be one of {KERNELS}, got {self.kernel!r}")
        if isinstance(self.gamma, str):
            if self.gamma not in ("scale", "auto"):
                raise ValueError(
                    f"gamma must be 'scale', 'auto' or a float > 0, got {self.gamma!r}"
                )
        elif not (isinstance(self.gamma, numbers.Real) and self.gamma > 0):
            raise ValueError(f"gamma must be 'scale', 'auto' or a float > 0, got {self.gamma!r}")
        if not (isinstance(self.C, numbers.Real) and self.C > 0):
            raise ValueError(f"C must be a float > 0, got {self.C!r}")
        if not (isinstance(self.tol, numbers.Real) and self.tol > 0):
            raise ValueError(f"tol must be a float > 0, got {self.tol!r}")
        mi = self.max_iter
        if isinstance(mi, bool) or not isinstance(mi, numbers.Integral) or (mi < 1 and mi != -1):
            raise ValueError(f"max_iter must be a positive integer or -1 (no limit), got {mi!r}")
        if self.dtype not in ("float64", "float32"):
            raise ValueError(f"dtype must be 'float64' or 'float32', got {self.dtype!r}")

    def _validate_Xy(self, X, y):
        """Training data: X dense float64 (sparse is densified), y 1-D (required)."""
        X, y = validate_data(self, X, y, accept_sparse="csr", dtype=np.float64)
        return (X.toarray() if sp.issparse(X) else X), y

    def _validate_X(self, X):
        """Test data, checked against the training data's features."""
        X = validate_data(self, X, accept_sparse="csr", dtype=np.float64, reset=False)
        return X.toarray() if sp.issparse(X) else X

    def _resolve_gamma(self, X: np.ndarray) -> float:
        if self.gamma == "scale":
            var = X.var()
            return 1.0 / (X.shape[1] * var) if var != 0 else 1.0
        if self.gamma == "auto":
            return 1.0 / X.shape[1]
        return float(self.gamma)

    def _precision(self):
        """(context, dtype) for the solve: float64 needs JAX's x64 mode, switched on for the
        fit only (jax.enable_x64 is a scoped config context, not a global flag)."""
        return jax.enable_x64(self.dtype == "float64"), np.dtype(self.dtype)

    def _device_kernel(self, Xp: np.ndarray, dtype) -> jax.Array:
        Xj = jnp.asarray(Xp, dtype)
        return kernel_matrix(self.kernel, Xj, Xj, jnp.asarray(self._gamma, dtype))

    def _max_iter(self) -> int:
        return NO_ITERATION_LIMIT if self.max_iter == -1 else int(self.max_iter)

    def _warn_if_stopped(self, n_iter: np.ndarray) -> None:
        if self.max_iter != -1 and (n_iter >= self.max_iter).any():
            warnings.warn(
                f"Solver terminated early (max_iter={self.max_iter}). Consider pre-processing "
                "your data with StandardScaler or MinMaxScaler.",
                ConvergenceWarning,
                stacklevel=3,
            )

    def _kernel_to_support(self, X) -> np.ndarray:
        check_is_fitted(self)
        X = self._validate_X(X)
        return _np_kernel(self.kernel, X, self.support_vectors_, self._gamma)

    @property
    def coef_(self) -> np.ndarray:
        """(n_classes (n_classes - 1) / 2 or 1, n_features) primal weights; linear kernel only."""
        check_is_fitted(self)
        if self.kernel != "linear":
            raise AttributeError("coef_ is only available when using a linear kernel")
        return self._linear_dual() @ self.support_vectors_


class SVC(ClassifierMixin, _BaseSVM):
    """C-support vector classification on kernels.svm's SMO (libsvm's algorithm in JAX).

    Multi-class problems are solved one-vs-one, all class pairs in one vmapped solve, and
    predicted by libsvm's vote. Parameters and fitted attributes have scikit-learn's SVC
    names and meanings (plus ``dtype``); the solver runs on JAX's default device,
    predictions in float64 NumPy.

    Parameters:
      C: box bound (> 0); scaled per sample by sample_weight and class_weight.
      kernel: "rbf" or "linear".
      gamma: "scale" (1 / (n_features X.var())), "auto" (1 / n_features) or a float > 0.
      tol: stopping tolerance on the maximal violating pair (libsvm's eps).
      class_weight: None, "balanced" or {class: weight}.
      max_iter: SMO iterations per class pair at most, -1 for no limit.
      decision_function_shape: "ovr" (votes plus bounded confidences, as scikit-learn) or
        "ovo" (the pairs' decision values).
      break_ties: with "ovr" and more than 2 classes, predict the argmax of the "ovr"
        decision function instead of the first class among tied votes.
      dtype: "float64" (libsvm's precision; JAX's x64 mode is switched on for the fit) or
        "float32" (half the memory and faster on a GPU; badly scaled data, a linear kernel on
        unscaled features say, then lose digits in the kernel matrix and so in the solution).

    Attributes:
      classes_, support_, support_vectors_, n_support_, dual_coef_ (n_classes - 1, n_SV)
      in libsvm's layout, intercept_ (n_pairs,), n_iter_ (n_pairs,), fit_status_ (0).
    """

    def __init__(
        self,
        C: float = 1.0,
        kernel: str = "rbf",
        gamma="scale",
        tol: float = 1e-3,
        class_weight=None,
        max_iter: int = -1,
        decision_function_shape: str = "ovr",
        break_ties: bool = False,
        dtype: str = "float64",
    ):
        self.C = C
        self.kernel = kernel
        self.gamma = gamma
        self.tol = tol
        self.class_weight = class_weight
        self.max_iter = max_iter
        self.decision_function_shape = decision_function_shape
        self.break_ties = break_ties
        self.dtype = dtype

    def fit(self, X, y, sample_weight=None):
        """Fit on X (n_samples, n_features) and class labels y (n_samples,)."""
        self._check_params()
        shape = self.decision_function_shape
        if shape not in ("ovr", "ovo"):
            raise ValueError(f"decision_function_shape must be 'ovr' or 'ovo', got {shape!r}")
        X, y = self._validate_Xy(X, y)
        check_classification_targets(y)
        self.classes_, labels = np.unique(y, return_inverse=True)
        n_classes = len(self.classes_)
        if n_classes < 2:
            raise ValueError(
                f"The number of classes has to be greater than one; got {n_classes} class"
            )
        sw = _check_sample_weight(sample_weight, X, dtype=np.float64)
        cw = compute_class_weight(self.class_weight, classes=self.classes_, y=y)
        bound = float(self.C) * sw * cw[labels]
        if not (bound > 0).any():
            raise ValueError("Invalid input - all samples have zero or negative weights.")
        if len(np.unique(labels[bound > 0])) < 2:
            raise ValueError(
                "Invalid input - all samples with positive weights belong to the same class."
            )
        self._gamma = self._resolve_gamma(X)
        Xp, lp, bp, mask = _padded(X, labels.astype(np.int32), np.maximum(bound, 0.0))
        precision, dtype = self._precision()
        with precision:
            sol = smo_svc_ovo(
                self._device_kernel(Xp, dtype),
                jnp.asarray(lp),
                jnp.asarray(bp, dtype),
                n_classes,
                mask=jnp.asarray(mask),
                tol=float(self.tol),
                max_iter=self._max_iter(),
            )
            n = len(X)
            alpha = np.asarray(sol.alpha, np.float64)[:, :n]  # (P, N)
            rho = np.asarray(sol.rho, np.float64)  # (P,)
            self.n_iter_ = np.asarray(sol.n_iter, np.int64)
        self._warn_if_stopped(self.n_iter_)
        pairs = class_pairs(n_classes)
        # Support vectors grouped by class, in sample order within a class (libsvm's order).
        is_sv = (alpha > 0).any(0)
        order = np.lexsort((np.arange(n), labels))
        self.support_ = order[is_sv[order]].astype(np.int32)
        sv_labels = labels[self.support_]
        self.support_vectors_ = X[self.support_]
        self.n_support_ = np.bincount(sv_labels, minlength=n_classes).astype(np.int32)
        # Per pair (a, b): coef_t = alpha_t y_t, y = +1 for class a; decision f = K c - rho.
        signs = np.array([np.where(labels == a, 1.0, -1.0) for a, _ in pairs])
        self._pair_coef = (alpha * signs)[:, self.support_]  # (P, n_SV)
        self._rho = rho
        # libsvm's dual_coef_ layout: an SV of class a holds its pair-(a, b) coefficient in
        # row b - 1, an SV of class b in row a.
        dual = np.zeros((n_classes - 1, len(self.support_)))
        for p, (a, b) in enumerate(pairs):
            dual[b - 1, sv_labels == a] = self._pair_coef[p, sv_labels == a]
            dual[a, sv_labels == b] = self._pair_coef[p, sv_labels == b]
        if n_classes == 2:  # scikit-learn's binary convention: positive means classes_[1]
            self.dual_coef_, self.intercept_ = -dual, rho.copy()
        else:
            self.dual_coef_, self.intercept_ = dual, -rho
        self.fit_status_ = 0
        self.shape_fit_ = X.shape
        return self

    def _linear_dual(self) -> np.ndarray:
        return -self._pair_coef if len(self.classes_) == 2 else self._pair_coef

    def _pair_decisions(self, X) -> np.ndarray:
        """(n_samples, n_pairs) decision values, positive for the pair's first class."""
        return self._kernel_to_support(X) @ self._pair_coef.T - self._rho

    def decision_function(self, X):
        """(n_samples,) for two classes (positive: classes_[1]), else (n_samples, n_classes)
        with "ovr" or (n_samples, n_pairs) with "ovo"."""
        f = self._pair_decisions(X)
        n_classes = len(self.classes_)
        if n_classes == 2:
            return -f[:, 0]
        if self.decision_function_shape == "ovo":
            return f
        votes, confidence = self._votes(f)
        return votes + confidence / (3.0 * (np.abs(confidence) + 1.0))

    def _votes(self, f: np.ndarray):
        n_classes = len(self.classes_)
        votes = np.zeros((len(f), n_classes))
        confidence = np.zeros((len(f), n_classes))
        for p, (a, b) in enumerate(class_pairs(n_classes)):
            votes[:, a] += f[:, p] > 0
            votes[:, b] += f[:, p] <= 0
            confidence[:, a] += f[:, p]
            confidence[:, b] -= f[:, p]
        return votes, confidence

    def predict(self, X):
        """(n_samples,) classes by libsvm's one-vs-one vote (ties: the first class)."""
        f = self._pair_decisions(X)
        if len(self.classes_) == 2:
            return self.classes_[(f[:, 0] <= 0).astype(int)]
        if self.break_ties and self.decision_function_shape == "ovr":
            votes, confidence = self._votes(f)
            return self.classes_[np.argmax(votes + confidence / (3 * (np.abs(confidence) + 1)), 1)]
        if self.break_ties:
            raise ValueError("break_ties must be False when decision_function_shape is 'ovo'")
        return self.classes_[np.argmax(self._votes(f)[0], axis=1)]


class SVR(RegressorMixin, _BaseSVM):
    """Epsilon-support vector regression on kernels.svm's SMO (libsvm's 2N-variable form).

    Parameters:
      C, kernel, gamma, tol, max_iter, dtype: as SVC.
      epsilon: half-width of the tube in which errors cost nothing (>= 0).

    Attributes:
      support_, support_vectors_, n_support_, dual_coef_ (1, n_SV) = alpha - alpha*,
      intercept_ (1,), n_iter_ (1,), fit_status_ (0); prediction dual_coef_ K + intercept_.
    """

    def __init__(
        self,
        C: float = 1.0,
        kernel: str = "rbf",
        gamma="scale",
        tol: float = 1e-3,
        epsilon: float = 0.1,
        max_iter: int = -1,
        dtype: str = "float64",
    ):
        self.C = C
        self.kernel = kernel
        self.gamma = gamma
        self.tol = tol
        self.epsilon = epsilon
        self.max_iter = max_iter
        self.dtype = dtype

    def fit(self, X, y, sample_weight=None):
        """Fit on X (n_samples, n_features) and targets y (n_samples,)."""
        self._check_params()
        if not (isinstance(self.epsilon, numbers.Real) and self.epsilon >= 0):
            raise ValueError(f"epsilon must be a float >= 0, got {self.epsilon!r}")
        X, y = self._validate_Xy(X, y)
        y = np.asarray(y, np.float64)
        sw = _check_sample_weight(sample_weight, X, dtype=np.float64)
        bound = float(self.C) * sw
        if not (bound > 0).any():
            raise ValueError("Invalid input - all samples have zero or negative weights.")
        self._gamma = self._resolve_gamma(X)
        Xp, zp, bp, mask = _padded(X, y, np.maximum(bound, 0.0))
        precision, dtype = self._precision()
        with precision:
            sol = smo_svr(
                self._device_kernel(Xp, dtype),
                jnp.asarray(zp, dtype),
                jnp.asarray(bp, dtype),
                jnp.asarray(self.epsilon, dtype),
                mask=jnp.asarray(mask),
                tol=float(self.tol),
                max_iter=self._max_iter(),
            )
            n = len(X)
            coef = np.asarray(sol.coef, np.float64)[:n]
            rho = float(sol.rho)
            self.n_iter_ = np.asarray([sol.n_iter], np.int64)
        self._warn_if_stopped(self.n_iter_)
        self.support_ = np.flatnonzero(coef != 0).astype(np.int32)
        self.support_vectors_ = X[self.support_]
        self.n_support_ = np.array([len(self.support_)], np.int32)
        self.dual_coef_ = coef[self.support_][None, :]
        self.intercept_ = np.array([-rho])
        self.fit_status_ = 0
        self.shape_fit_ = X.shape
        return self

    def _linear_dual(self) -> np.ndarray:
        return self.dual_coef_

    def predict(self, X):
        """(n_samples,) predicted targets."""
        return self._kernel_to_support(X) @ self.dual_coef_[0] + self.intercept_[0]
