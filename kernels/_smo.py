"""What both SMO loops share (kernels/svm.py's XLA while loop and kernels/svm_pallas.py's
GPU kernel): the index sets of libsvm's working-set selection and its curvature floor.

One module that neither solver file owns, so that neither imports the other for them.
"""

from __future__ import annotations

from jax import Array

# The floor libsvm puts under a non-positive curvature a_ij = K_ii + K_jj - 2 K_ij.
TAU = 1e-12


def violations(y: Array, G: Array, alpha: Array, C: Array, mask: Array):
    """(I_up (N,) bool, I_low (N,) bool, -y G (N,)): the sets the pair is chosen from and
    each multiplier's violation, for labels y, gradient G, multipliers alpha and bounds C
    (all (N,)); samples outside ``mask`` are in neither set."""
    up = mask & (((y > 0) & (alpha < C)) | ((y < 0) & (alpha > 0)))
    low = mask & (((y > 0) & (alpha > 0)) | ((y < 0) & (alpha < C)))
    return up, low, -y * G
