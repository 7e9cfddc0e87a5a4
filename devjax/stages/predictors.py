"""The learned predictors of Stage II as an API: ``aff(b, f)`` and ``eff(b, f, end)``.

Stage II stores, per executed primitive b, an RBF C-SVC affordance detector and four
epsilon-SVR effect predictors in ``stage2/models.npz``; ``load_predictors(run_dir)`` reads
them back, and Stage III (or a researcher) calls

- ``aff(b, f) -> (M,) bool``: does an object with features f (M, 43) afford primitive b;
- ``eff(b, f, end) -> (M, 4)``: the predicted effect of b with end offset ``end`` (M, 3) on
  it, ``f_after - f_before`` of the features in ``EFFECT_FEATURES`` (visibility, x, y, z;
  paper footnote 5); ``apply_effect`` adds it to f;
- ``eff_held(b, f, end) -> (M, 4)``: the same for an object in the hand (its offsets are
  the hand's where ``stage2.in_hand_offsets`` is ``hand``): primitive b's own in-hand
  predictor where Stage II learned one (``stage2.in_hand_effect: own`` or ``follow``),
  else ``eff``'s. With ``follow`` the model learned the displacement less the end (a held
  object follows the hand) and ``eff_held`` adds the end back (``held_follows``).

Both accept one object (43,) too, and run as jitted functions of an ``SVMModel`` pytree.
"""

from __future__ import annotations

import dataclasses
import json
import zipfile
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from devjax.perception.features import N_FEATURES
from kernels.precision import PRECISION, matmul

EFFECT_FEATURES = (0, 1, 2, 3)  # visibility, position x, y, z
EFFECT_NAMES = ("visibility", "x", "y", "z")
MODELS_NAME = "models.npz"
INDEX_NAME = "models.json"
# What predicts the effect on a held object (stage2.in_hand_effect): its own model per
# primitive of the displacement less the hand's motion, or of the displacement, or the
# table's eff_b learned from both.
IN_HAND_EFFECTS = ("follow", "own", "shared")


class SVMModel(NamedTuple):
    """B kernel machines on one standardised training set (S rows, D inputs).

    output_b(x) = y_scale_b * (sum_s coef_bs exp(-gamma_b |z - support_s|^2) + bias_b)
    + y_mean_b, with z = (x - x_mean) / x_scale. A classifier (B = 1) says yes where the
    output is > 0.

    Fields:
      x_mean, x_scale: (D,) input standardisation.
      support: (S, D) standardised training inputs (rows with coef 0 in every output may
        stay: they add nothing).
      coef: (B, S) dual coefficients; bias: (B,); gamma: (B,) RBF widths.
      y_mean, y_scale: (B,) output de-standardisation (0 and 1 for a classifier).
    """

    x_mean: Array
    x_scale: Array
    support: Array
    coef: Array
    bias: Array
    gamma: Array
    y_mean: Array
    y_scale: Array


@jax.jit
def svm_output(model: SVMModel, X: Array) -> Array:
    """(M, B) outputs of the model's B machines for inputs X (M, D)."""
    Z = (X - model.x_mean) / model.x_scale
    S = model.support
    d = (Z * Z).sum(1)[:, None] - 2.0 * matmul(Z, S.T) + (S * S).sum(1)[None, :]  # (M, S)
    K = jnp.exp(-model.gamma[:, None, None] * jnp.maximum(d, 0.0)[None])  # (B, M, S)
    out = jnp.einsum("bms,bs->mb", K, model.coef, precision=PRECISION) + model.bias
    return out * model.y_scale + model.y_mean


def _rows(a, width: int, name: str) -> tuple[Array, bool]:
    a = jnp.asarray(a, jnp.float32)
    single = a.ndim == 1
    a = jnp.atleast_2d(a)
    if a.ndim != 2 or a.shape[1] != width:
        raise ValueError(f"{name} must have shape ({width},) or (M, {width}), got {a.shape}")
    return a, single


def _effect_inputs(f, end) -> tuple[Array, Array, bool]:
    """Features (M, 43) and ends (M, 3) (one end broadcast to every row), and whether one
    object was given."""
    X, single = _rows(f, N_FEATURES, "f")
    E, _ = _rows(end, 3, "end")
    if E.shape[0] != X.shape[0]:
        E = jnp.broadcast_to(E, (X.shape[0], 3))
    return X, E, single


@dataclasses.dataclass(frozen=True)
class Predictors:
    """The affordance detector and effect predictor of every executed primitive, and
    (``effect_held``, where Stage II learned them) the effect predictors of the primitives
    on the object in the hand: of the displacement less the end where ``held_follows``."""

    affordance: dict[str, SVMModel]
    effect: dict[str, SVMModel]
    info: dict = dataclasses.field(default_factory=dict)
    effect_held: dict[str, SVMModel] = dataclasses.field(default_factory=dict)
    held_follows: bool = False

    def held_model(self, b: str) -> SVMModel:
        """Primitive b's effect predictor for the object in the hand: its own, else the
        table's (one eff_b learned from both: ``stage2.in_hand_effect: shared``)."""
        if b in self.effect_held:
            return self.effect_held[b]
        return self._model(self.effect, b, "effect")

    @property
    def primitives(self) -> tuple[str, ...]:
        return tuple(self.affordance)

    def _model(self, table: dict[str, SVMModel], b: str, what: str) -> SVMModel:
        if b not in table:
            raise ValueError(f"no {what} model for primitive {b!r}; there are: {list(table)}")
        return table[b]

    def aff(self, b: str, f) -> Array:
        """(M,) bool: objects with features f (M, 43) afford primitive b ((43,) -> ())."""
        X, single = _rows(f, N_FEATURES, "f")
        yes = svm_output(self._model(self.affordance, b, "affordance"), X)[:, 0] > 0
        return yes[0] if single else yes

    def eff(self, b: str, f, end) -> Array:
        """(M, 4) predicted effect (visibility, x, y, z) of primitive b with end offsets end
        (M, 3) on objects with features f (M, 43) ((43,), (3,) -> (4,))."""
        X, E, single = _effect_inputs(f, end)
        out = svm_output(self._model(self.effect, b, "effect"), jnp.concatenate([X, E], 1))
        return out[0] if single else out

    def eff_held(self, b: str, f, end) -> Array:
        """As ``eff``, for the object in the hand (``held_model``)."""
        X, E, single = _effect_inputs(f, end)
        out = svm_output(self.held_model(b), jnp.concatenate([X, E], 1))
        if self.held_follows and b in self.effect_held:
            out = out.at[:, 1:4].add(E)
        return out[0] if single else out


def apply_effect(f: Array, effect: Array) -> Array:
    """Features after an effect: f (..., 43) + effect (..., 4) on EFFECT_FEATURES."""
    return jnp.asarray(f).at[..., jnp.array(EFFECT_FEATURES)].add(effect)


def save_predictors(directory: str | Path, predictors: Predictors) -> None:
    """Write models.npz and models.json into ``directory``."""
    d = Path(directory)
    arrays = {}
    tables = (("aff", predictors.affordance), ("eff", predictors.effect),
              ("held", predictors.effect_held))  # fmt: skip
    for kind, table in tables:
        for name, model in table.items():
            for field, value in model._asdict().items():
                arrays[f"{kind}/{name}/{field}"] = np.asarray(value, np.float32)
    np.savez_compressed(d / MODELS_NAME, **arrays)
    index = {
        "affordance": list(predictors.affordance),
        "effect": list(predictors.effect),
        "effect_held": list(predictors.effect_held),
        "held_follows": predictors.held_follows,
        "effect_features": list(EFFECT_NAMES),
        **predictors.info,
    }
    (d / INDEX_NAME).write_text(json.dumps(index, indent=2) + "\n")


def load_predictors(run_dir: str | Path) -> Predictors:
    """The predictors of a run directory (or of its ``stage2`` folder)."""
    d = Path(run_dir)
    if not (d / MODELS_NAME).exists():
        d = d / "stage2"
    if not (d / MODELS_NAME).exists():
        raise FileNotFoundError(f"no Stage II models in {str(run_dir)!r} (run stage 2 first)")
    try:
        index = json.loads((d / INDEX_NAME).read_text())
        with np.load(d / MODELS_NAME) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as e:
        raise ValueError(f"the Stage II models in {str(d)!r} cannot be read: {e} (a damaged "
                         f"{INDEX_NAME} or {MODELS_NAME}: `devjax check`)") from None  # fmt: skip

    def table(kind: str, names: list[str]) -> dict[str, SVMModel]:
        return {
            n: SVMModel(**{f: jnp.asarray(arrays[f"{kind}/{n}/{f}"]) for f in SVMModel._fields})
            for n in names
        }

    try:
        own = ("affordance", "effect", "effect_held", "held_follows")
        info = {k: v for k, v in index.items() if k not in own}
        return Predictors(table("aff", index["affordance"]), table("eff", index["effect"]), info,
                          table("held", index.get("effect_held", [])),
                          bool(index.get("held_follows", False)))  # fmt: skip
    except KeyError as e:
        raise ValueError(f"the Stage II models in {str(d)!r} lack {e} (a damaged "
                         f"{INDEX_NAME} or {MODELS_NAME}: `devjax check`)") from None  # fmt: skip
