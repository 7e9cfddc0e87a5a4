"""Pure JAX numerics for devjax (no MuJoCo import): trajectories, clustering, kernel machines.

Every function here works on one world or one dataset; batch with ``jax.vmap`` in the caller.
"""

from kernels.dtw import dtw_cluster, dtw_distance, dtw_matrix, kmedoids
from kernels.kmeans import kmeans
from kernels.minjerk import minjerk, minjerk_via
from kernels.svm import (
    ovo_predict,
    rbf_kernel,
    scale_gamma,
    smo_svc,
    smo_svc_ovo,
    smo_svr,
    svc_decision,
    svr_predict,
)
from kernels.xmeans import xmeans

__all__ = [
    "dtw_cluster",
    "dtw_distance",
    "dtw_matrix",
    "kmeans",
    "kmedoids",
    "minjerk",
    "minjerk_via",
    "ovo_predict",
    "rbf_kernel",
    "scale_gamma",
    "smo_svc",
    "smo_svc_ovo",
    "smo_svr",
    "svc_decision",
    "svr_predict",
    "xmeans",
]
