"""Pure JAX numerics for devjax (no MuJoCo import): trajectories, clustering, kernel machines,
and the scores an active learner chooses its next executions by.

Every function here works on one world or one dataset; batch with ``jax.vmap`` in the caller.
"""

from kernels.acquisition import (
    bootstrap_counts,
    committee_spread,
    learning_progress,
    margin_uncertainty,
    select_diverse,
    vote_disagreement,
)
from kernels.dtw import dtw_cluster, dtw_distance, dtw_matrix, kmedoids
from kernels.em import em
from kernels.kmeans import kmeans
from kernels.minjerk import minjerk, minjerk_via
from kernels.svm import (
    kernel_matrix,
    linear_kernel,
    ovo_predict,
    rbf_kernel,
    scale_gamma,
    smo_svc,
    smo_svc_ovo,
    smo_svr,
    svc_decision,
    svr_predict,
)
from kernels.svm_cv import GridSearchResult, cv_predict, grid_search_cv
from kernels.xmeans import xmeans

__all__ = [
    "GridSearchResult",
    "bootstrap_counts",
    "committee_spread",
    "cv_predict",
    "dtw_cluster",
    "dtw_distance",
    "dtw_matrix",
    "em",
    "grid_search_cv",
    "kernel_matrix",
    "kmeans",
    "kmedoids",
    "learning_progress",
    "linear_kernel",
    "margin_uncertainty",
    "minjerk",
    "minjerk_via",
    "ovo_predict",
    "rbf_kernel",
    "scale_gamma",
    "select_diverse",
    "smo_svc",
    "smo_svc_ovo",
    "smo_svr",
    "svc_decision",
    "svr_predict",
    "vote_disagreement",
    "xmeans",
]
