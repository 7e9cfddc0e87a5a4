"""Stage II on a tiny run (4 boxes, 1 s swipes, the CPU engine): the artifacts and the
predictors API, the same curves for the same seed, resume across the stage boundary, the
paper's result rule, and the errors of a stage that cannot run."""

import json
import shutil

import numpy as np
import pytest

from canonical import TINY_STAGE2
from devjax.run import config, pipeline
from devjax.run import stage2 as stage2_run
from devjax.stages import RunConfig, apply_effect, kind_of, load_predictors
from devjax.stages.predictors import save_predictors, svm_output
from devjax.stages.stage2 import (
    effect_curves,
    executed_primitives,
    judge_success,
    signature_set,
)
from devjax.stages.stage2.curves import effect_rows
from devjax.stages.stage2.models import fit_predictors

TINY = TINY_STAGE2


def tiny(*more):
    return config.load(RunConfig, None, [*TINY, *more])


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run2")
    pipeline.run(tiny(), out, stages=[1, 2], log=lambda s: None)
    return out


def _read(d, name):
    return json.loads((d / "stage2" / name).read_text())


def test_stage2_artifacts_and_summary(run_dir):
    for name in ("affordance.npz", "effect.npz", "curves.json", "models.npz", "models.json",
                 "study.json", "objects.json", "ml_comparison.json", "fig11.png", "fig12.png",
                 "summary.json", "timings.json", "done.json"):  # fmt: skip
        assert (run_dir / "stage2" / name).exists(), name
    summary = _read(run_dir, "summary.json")
    names = summary["primitives"]
    assert names and "no-touch" not in names
    assert set(summary["affordance_accuracy"]) == set(names)
    assert all(0.0 <= v <= 1.0 for v in summary["affordance_accuracy"].values())
    assert all(v >= 0 for v in summary["effect_error_cm"].values())
    curves = _read(run_dir, "curves.json")
    for b in names:
        pts = curves["affordance"][b]["points"]
        assert [p["train_objects"] for p in pts] == [2, 3]
        assert all(len(p["per_split"]) == 3 for p in pts)
    with np.load(run_dir / "stage2" / "affordance.npz") as z:
        assert z["feat_before"].shape == (4 * len(names) * 2, 43)
        assert z["success"].dtype == bool
    # Stage II.b: 3-D ends (heights in stage2.end_height above the centre) and, after a
    # grasp, executions that start with the object in the hand (flagged in_hand).
    with np.load(run_dir / "stage2" / "effect.npz") as z:
        plain = 4 * len(names) * 2
        assert z["in_hand"].dtype == bool and not z["in_hand"][:plain].any()
        lo, hi = tiny().stage2.end_height
        assert (z["end"][:plain, 2] >= lo).all() and (z["end"][:plain, 2] <= hi).all()
        assert len(np.unique(z["end"][:plain, 2])) == plain
        if "grasp" in names:
            assert len(z["in_hand"]) > plain and z["in_hand"].any()
    assert all(len(v) == 3 and min(v) >= 0 for v in summary["effect_axis_error_cm"].values())
    report = (run_dir / "report.md").read_text()
    assert "## Stage II" in report and "stage2/fig11.png" in report
    assert "Where the time went (s): affordance executions" in report
    timings = _read(run_dir, "timings.json")
    assert {"affordance_rollout_s", "effect_perception_s"} <= set(timings)
    assert "seconds" not in summary  # the summary is a function of config and seed alone
    objects = _read(run_dir, "objects.json")
    assert [r["object"] for r in objects] == ["box4", "box5", "box6", "box8"]
    assert objects[0]["spec"]["size"] == [0.04, 0.04, 0.04]  # enough to rebuild each object
    cmp_ = _read(run_dir, "ml_comparison.json")
    assert set(cmp_) >= {"jax", "sklearn", "splits"}


def test_predictors_load_and_predict_batched(run_dir):
    pred = load_predictors(run_dir)
    with np.load(run_dir / "stage2" / "effect.npz") as z:
        f = np.nan_to_num(z["feat_before"][:5])
        end = z["end"][:5]
    for b in pred.primitives:
        yes = np.asarray(pred.aff(b, f))
        assert yes.shape == (5,) and yes.dtype == bool
        assert np.asarray(pred.aff(b, f[0])).shape == ()
    for b in pred.effect:
        e = np.asarray(pred.eff(b, f, end))
        assert e.shape == (5, 4) and np.isfinite(e).all()
        assert np.asarray(pred.eff(b, f[0], end[0])).shape == (4,)
        after = np.asarray(apply_effect(f, e))
        np.testing.assert_allclose(after[:, 4:], f[:, 4:])
        np.testing.assert_allclose(after[:, :4], f[:, :4] + e, atol=1e-6)
    with pytest.raises(ValueError, match="no affordance model"):
        pred.aff("juggle", f)
    with pytest.raises(ValueError, match="shape"):
        pred.aff(pred.primitives[0], f[:, :40])


def test_the_in_hand_effect_predictors_learn_from_every_in_hand_execution(run_dir, tmp_path):
    """stage2.in_hand_effect own: eff_b learns from the successful executions that began
    on the table, each primitive's in-hand predictor from all that began in the hand, and
    eff_held answers with it; follow (the default): the same, of the displacement less the
    end; shared: one eff_b. The tiny run's Stage I finds no grasp (so no in-hand
    executions): the second execution of each object is flagged as in-hand here."""
    with np.load(run_dir / "stage2" / "effect.npz") as z:
        eff = {k: z[k] for k in z.files}
    with np.load(run_dir / "stage2" / "affordance.npz") as z:
        aff = {k: z[k] for k in z.files}
    executed = _read(run_dir, "executed.json")
    curves, summary = _read(run_dir, "curves.json"), _read(run_dir, "summary.json")
    assert set(summary["in_hand_effect_error_cm"]) == {
        b for b, c in curves["in_hand"].items() if c["points"]
    }
    first = np.r_[True, eff["object"][1:] != eff["object"][:-1]]
    eff["in_hand"] = ~first & (eff["primitive"] == 0)
    eff["success"][eff["in_hand"]] = False  # an in-hand row learns whatever its outcome
    for b in range(len(executed)):
        table, held = effect_rows(eff, b, "table"), effect_rows(eff, b, "in_hand")
        shared = effect_rows(eff, b, "shared")
        assert eff["success"][table].all() and not eff["in_hand"][table].any()
        assert eff["in_hand"][held].all() and (eff["primitive"][held] == b).all()
        assert set(shared) == set(table) | set(held[eff["success"][held]])
    with pytest.raises(ValueError, match="part must be one of"):
        effect_rows(eff, 0, "palm")
    name = executed[0]["name"]
    rows = effect_rows(eff, 0, "in_hand")
    assert len(rows) >= 2
    f, end = np.nan_to_num(eff["feat_before"][rows]), eff["end"][rows]
    pred, _ = fit_predictors(aff, eff, executed, tiny("ml.folds=2", "stage2.in_hand_effect=own"))
    assert set(pred.effect_held) == {name}
    own = np.asarray(pred.eff_held(name, f, end))
    assert own.shape == (len(rows), 4) and not np.allclose(own, pred.eff(name, f, end))
    save_predictors(tmp_path, pred)
    back = load_predictors(tmp_path)
    assert set(back.effect_held) == {name}
    np.testing.assert_allclose(back.eff_held(name, f, end), own, atol=1e-6)
    shared, _ = fit_predictors(aff, eff, executed,
                               tiny("ml.folds=2", "stage2.in_hand_effect=shared"))  # fmt: skip
    assert not shared.effect_held
    np.testing.assert_array_equal(shared.eff_held(name, f, end), shared.eff(name, f, end))
    # follow: the in-hand model learned the displacement less the end, eff_held adds it.
    follow, _ = fit_predictors(aff, eff, executed,
                               tiny("ml.folds=2", "stage2.in_hand_effect=follow"))  # fmt: skip
    assert follow.held_follows and set(follow.effect_held) == {name}
    raw = np.asarray(svm_output(follow.effect_held[name], np.c_[f, end]))
    got = np.asarray(follow.eff_held(name, f, end))
    np.testing.assert_allclose(got[:, 1:4], raw[:, 1:4] + end, atol=1e-6)
    np.testing.assert_allclose(got[:, 0], raw[:, 0], atol=1e-6)
    save_predictors(tmp_path, follow)
    assert load_predictors(tmp_path).held_follows


def test_same_seed_same_curves_and_resume_across_the_stage_boundary(run_dir, tmp_path):
    # Stage I alone, then Stage II resumed from its artifacts, equals one run of both.
    pipeline.run(tiny(), tmp_path, stages=[1], log=lambda s: None)
    logs = []
    pipeline.run(tiny(), tmp_path, stages=[1, 2], resume=True, log=logs.append)
    assert any("stage 1: complete, skipped" in line for line in logs)
    for name in ("curves.json", "summary.json", "study.json"):
        assert _untimed(_read(tmp_path, name)) == _untimed(_read(run_dir, name)), name


def _untimed(obj):
    """The JSON without its wall times (the only part that may differ between runs)."""
    if isinstance(obj, dict):
        return {k: _untimed(v) for k, v in obj.items() if k != "seconds"}
    if isinstance(obj, list):
        return [_untimed(v) for v in obj]
    return obj


def test_too_few_successful_objects_give_no_effect_curve_and_the_report_says_why(run_dir, tmp_path):
    # One primitive succeeded on one object only: with one test object a split has nothing
    # to train on, so the curve is empty and the report names the counts.
    cfg = tiny()
    n = 8
    arrays = {
        "diverged": np.zeros(n, bool),
        "feat_before": np.ones((n, 43), np.float32),
        "feat_after": np.ones((n, 43), np.float32),
        "end": np.zeros((n, 3), np.float32),
        "primitive": np.zeros(n, int),
        "object": np.repeat(np.arange(4), 2),
        "success": np.r_[True, True, np.zeros(n - 2, bool)],
    }
    out = effect_curves(arrays, [{"name": "push"}], cfg)
    assert out["push"] == {"points": [], "seconds": 0.0, "n": 2, "objects": 1}
    d = tmp_path / "stage2"
    shutil.copytree(run_dir / "stage2", d)
    curves = _read(tmp_path, "curves.json")
    b = next(iter(curves["effect"]))
    curves["effect"][b] = out["push"]
    (d / "curves.json").write_text(json.dumps(curves))
    report = "\n".join(stage2_run.report(d))
    assert f"- effect {b} (cm): none: 2 successful executions on 1 objects" in report


def test_stage2_needs_stage1(tmp_path):
    with pytest.raises(ValueError, match="stage 2 needs stage 1"):
        pipeline.run(tiny(), tmp_path, stages=[2], log=lambda s: None)


def _prim(name, size, sig):
    return {"name": name, "size": size, "signature": sig.tolist(), "params": {}}


def test_result_rule_and_executed_primitives():
    T = 10
    none = np.zeros((T, 2))
    push = np.zeros((T, 2))
    push[3:6, 1] = 1
    grasp = np.zeros((T, 2))
    grasp[4:, :] = 1
    release = grasp.copy()
    release[8:] = 0
    prims = [_prim("release", 9, release), _prim("no-touch", 8, none), _prim("grasp", 5, grasp),
             _prim("push", 4, push), _prim("grasp-2", 3, grasp * 0.9)]  # fmt: skip
    ex = executed_primitives(prims)
    assert [p["name"] for p in ex] == ["release", "grasp", "push"]
    assert ex[1]["stage1_name"] == "grasp" and kind_of("grasp-2") == "grasp"
    sigs, kinds = signature_set(prims, "all")
    assert sigs.shape == (5, T, 2) and kinds.count("grasp") == 2
    tac = np.stack([grasp, release, push, none]).astype(bool)
    ok = judge_success(tac, np.array(["grasp", "grasp", "push", "push"]), sigs, kinds)
    np.testing.assert_array_equal(ok, [True, False, True, False])
    sigs, kinds = signature_set(prims, "representatives")
    assert kinds == ["release", "no-touch", "grasp", "push"]


@pytest.mark.parametrize(
    "override, message",
    [
        ("stage2.test_objects=30", "test_objects"),
        ("stage2.objects=[box5,teapot]", "unknown object"),
        ("stage2.objects=[box5,box5,box6]", "repeat"),
        ("stage2.train_sizes=[0]", "train_sizes"),
        ("stage2.signatures=nearest", "signatures"),
        ("stage2.end_reach=[0.2,0.1]", "end_reach"),
        ("stage2.end_height=[0.1,0.0]", "end_height"),
        ("stage2.end_height=[0.1]", "stage2.end_height: expected a list of 2 values"),
        ("stage2.in_hand_trials=-1", "in_hand_trials"),
        ("stage2.in_hand_offsets=palm", "in_hand_offsets"),
        ("stage2.in_hand_end_reach=[0.1,0.0]", "in_hand_end_reach"),
        ("stage2.in_hand_effect=both", "in_hand_effect"),
        ("stage2.in_hand_effect=follow stage2.in_hand_offsets=object", "follow needs"),
        ("stage3.oracle_seeds=-1", "oracle_seeds"),
        ("stage3.held_position=guess", "held_position"),
        ("stage2.study_heights=[0.5]", "study_heights"),
        ("stage2.random_objects=-1", "random_objects"),
        ("stage2.random_objects=many", "stage2.random_objects: expected an integer"),
        ("stage2.objects=[box5] stage2.random_objects=2", "test_objects"),
        ("ml.backend=torch", "backend"),
        ("ml.Cs=[]", "Cs"),
        ("ml.folds=1", "folds"),
    ],
)
def test_stage2_config_errors_name_the_key(override, message):
    with pytest.raises(config.ConfigError, match=message):
        config.load(RunConfig, None, override.split())
