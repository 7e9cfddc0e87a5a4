"""Active exploration (stages/stage2/active.py, committee.py, exploration_study.py,
run/exploration.py): the committee's member 0 against scikit-learn at the same grid point,
the rules' arithmetic, and the tiny run's Stage II explored actively and its exploration
study (stage 5): artifacts, equal budgets, shared first rounds, determinism, errors."""

import json

import jax
import numpy as np
import pytest
from sklearn.svm import SVC, SVR

from canonical import tiny_stage3 as tiny
from devjax.run import config, pipeline, sweep_point
from devjax.run import stage2 as stage2_run
from devjax.run.check import check
from devjax.stages import stage1_active
from devjax.stages.config import ActiveConfig, ExplorationConfig, MLConfig, RunConfig
from devjax.stages.exploration import explore
from devjax.stages.learners import fit_models, grouped_folds
from devjax.stages.stage1 import kind_of
from devjax.stages.stage2 import active, committee, exploration_study
from devjax.stages.stage2.committee import Choice
from devjax.stages.stage2.trials import executed_primitives

ML = MLConfig()
# float32 SMO against libsvm's float64 at tol 1e-3 (tests/test_svm.py's tolerance)
DECISION_TOL = 2e-2


def _problem(n=60, d=5, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, d))
    y = (X[:, 0] + 0.5 * X[:, 1] ** 2 + 0.3 * rng.normal(size=n) > 0.4).astype(float)
    return X, y, rng.integers(0, 6, n)


def test_member_zero_is_scikit_learns_svc_and_svr_at_the_same_point():
    X, y, groups = _problem()
    choice = Choice(np.array([10.0], np.float32), np.array([0.05], np.float32),
                    np.array([0.1], np.float32), len(X))  # fmt: skip
    c = committee.fit_committee("svc", X, y[None], np.ones((1, len(X)), bool), groups, 3,
                                jax.random.key(0), ML, choice=choice)  # fmt: skip
    Z = (X - X.mean(0)) / X.std(0)
    ref = SVC(C=10.0, gamma=0.05, tol=1e-3).fit(Z, y)
    f = c.predict(X[:20])[0, 0]
    np.testing.assert_allclose(f, ref.decision_function(Z[:20]), atol=DECISION_TOL)
    assert c.predict(X).shape == (4, 1, len(X))
    t = X[:, 2] - X[:, 3] + 0.1 * X[:, 0] ** 2
    c = committee.fit_committee("svr", X, t[None], np.ones((1, len(X)), bool), groups, 2,
                                jax.random.key(0), ML, choice=choice)  # fmt: skip
    ref = SVR(C=10.0, gamma=0.05, epsilon=0.1, tol=1e-3).fit(Z, (t - t.mean()) / t.std())
    pred = c.predict(X[:20])[0, 0]
    want = ref.predict(Z[:20]) * t.std() + t.mean()
    np.testing.assert_allclose(pred, want, atol=DECISION_TOL * t.std())


def test_a_committee_chooses_by_grouped_cv_and_one_class_is_a_constant():
    X, y, groups = _problem()
    c = committee.fit_committee("svc", X, y[None], np.ones((1, len(X)), bool), groups, 3,
                                jax.random.key(1), ML)  # fmt: skip
    assert c.choice.rows == len(X)
    # the grid point Stage II's learner picks on the same rows and object folds
    folds = grouped_folds(groups, np.unique(groups), ML.folds)
    _, best, _ = fit_models("svc", X, y[None], np.ones((1, len(X)), bool), folds, ML)
    assert np.isclose(c.choice.C[0], ML.Cs[best[0, 0]])
    assert np.isclose(c.choice.gamma[0], ML.gammas[best[0, 1]])
    ones = np.ones(len(X))
    c = committee.fit_committee("svc", X, ones[None], np.ones((1, len(X)), bool), groups, 3,
                                jax.random.key(1), ML)  # fmt: skip
    assert (c.predict(X[:7]) > 0).all()  # every member says success
    few = committee.fit_committee("svr", X[:3], y[None, :3], np.ones((1, 3), bool),
                                  groups[:3], 2, jax.random.key(1), ML)  # fmt: skip
    np.testing.assert_allclose(few.predict(X[:4]), y[:3].mean(), atol=1e-6)  # the mean


def test_split_counts_and_arm_shares():
    assert active.split_counts(np.array([0.5, 0.25, 0.25]), 10).tolist() == [5, 3, 2]
    assert active.split_counts(np.array([1 / 3] * 3), 7).sum() == 7
    flat = [np.array([5.0, 5.0, 5.0])] * 4
    np.testing.assert_allclose(active.arm_shares(flat, 2, 0.2), 1 / 3)  # no progress: even
    np.testing.assert_allclose(active.arm_shares(flat[:3], 2, 0.2), 1 / 3)  # too few rounds
    learning = [np.array([9.0, 5.0, np.nan]), np.array([8.0, 5.0, np.nan]),
                np.array([5.0, 5.0, 4.0]), np.array([3.0, 5.0, np.nan])]  # fmt: skip
    shares = active.arm_shares(learning, 2, 0.3)
    assert shares[0] > shares[1] == shares[2] == pytest.approx(0.1)  # the floor, evenly
    assert shares.sum() == pytest.approx(1.0)


def test_plateau_is_where_the_curve_stays_near_its_end():
    x = [10, 20, 30, 40, 50]
    assert exploration_study.plateau_at(x, [10, 6, 4.2, 4.5, 4.0], 0.1) == 30
    assert exploration_study.plateau_at(x, [10, 6, 4.2, 5, 4.0], 0.1) == 50  # 5 is not within 0.6
    assert exploration_study.plateau_at(x, [0.5, 0.7, 0.9, 0.9, 0.9], 0.1, True) == 30
    assert exploration_study.plateau_at(x, [4, 5, 6, 6, 6], 0.1) == 10  # never improved
    assert exploration_study.plateau_at(x, [4, None, 6, 6, 6], 0.1) is None


def test_bad_exploration_settings_are_named():
    with pytest.raises(ValueError, match="rule must be one of"):
        ActiveConfig(rule="greedy")
    with pytest.raises(ValueError, match="members must be >= 2"):
        ActiveConfig(members=1)
    with pytest.raises(ValueError, match="rules must be distinct"):
        ExplorationConfig(rules=("random", "random"))
    with pytest.raises(ValueError, match="rounds must be >= 2"):
        ExplorationConfig(rounds=1)
    with pytest.raises(config.ConfigError, match="explore"):
        config.load(RunConfig, None, ["stage2.explore=clever"])


STUDY = [
    "stage1.active.batch=4",
    "stage2.explore=active",
    "stage2.active.batch=8",
    "stage2.active.placements=2",
    "stage2.active.ends=2",
    "exploration.seeds=2",
    "exploration.rules=[random,combined,progress]",
    "exploration.rounds=2",
    "exploration.test_trials=1",
]


@pytest.fixture(scope="module")
def explored(tmp_path_factory):
    """The tiny run's Stage I and the exploration study on it (Stage II is not needed)."""
    out = tmp_path_factory.mktemp("explored")
    lines = []
    pipeline.run(tiny(*STUDY), out, stages=[1, 5], log=lines.append)
    return out, lines


def _read(path):
    return json.loads(path.read_text())


def test_stage2_explored_actively_spends_the_random_budget(explored, tmp_path):
    out, _ = explored
    cfg = tiny(*STUDY)
    prims = _read(out / "stage1" / "primitives.json")
    executed = executed_primitives(prims)
    lines = []
    data, rounds = active.explore_stage2(cfg, list(cfg.stage2.object_specs()), executed,
                                         prims, jax.random.key(0), log=lines.append)  # fmt: skip
    budget = cfg.stage2.effect_trials * cfg.stage2.n_objects * len(executed)
    assert rounds[-1]["executions"] == budget == len(data["object"])
    assert [r["executions"] for r in rounds] == [min(8 * (i + 1), budget)
                                                 for i in range(len(rounds))]  # fmt: skip
    assert sum(rounds[-1]["per_primitive"]) == budget
    assert "success" not in data  # labelled by run_stage2, with the in-hand rows
    assert any(line.startswith("explore: round") for line in lines)
    d = tmp_path / "stage2"
    d.mkdir()
    (d / "explore.json").write_text(json.dumps(rounds))
    assert f"in {len(rounds)} rounds" in stage2_run._explored(d, [p["name"] for p in executed])[0]


# 17 s (CI's 20 min): explore_stage2 itself stays in CI (the test above).
@pytest.mark.slow
def test_the_pipelines_stage2_explored_actively(tmp_path):
    """Stage II of a run with stage2.explore: active: the rounds' executions, then the
    in-hand ones as before, and the report's line."""
    cfg = tiny(*STUDY)
    pipeline.run(cfg, tmp_path, stages=[1, 2], log=lambda s: None)
    executed = _read(tmp_path / "stage2" / "executed.json")
    rounds = _read(tmp_path / "stage2" / "explore.json")
    budget = cfg.stage2.effect_trials * cfg.stage2.n_objects * len(executed)
    eff = np.load(tmp_path / "stage2" / "effect.npz")
    assert rounds[-1]["executions"] == budget == (~eff["in_hand"]).sum()
    assert "chosen actively, in" in (tmp_path / "report.md").read_text()


def test_the_study_compares_rules_on_equal_budgets_and_the_same_first_round(explored):
    out, _ = explored
    cfg = tiny(*STUDY)
    s = _read(out / "exploration" / "summary.json")
    runs = _read(out / "exploration" / "runs.json")
    budget, _ = exploration_study.study_budget(cfg, len(s["primitives"]))
    assert s["budget"] == budget and s["executions"][-1] == budget
    assert len(runs) == 2 * 3 and {r["rule"] for r in runs} == {"random", "combined", "progress"}
    for seed in (0, 1):
        first = [r["history"][0] for r in runs if r["seed"] == seed]
        assert all(h == first[0] for h in first)  # round 0: the same random batch
    for rule in s["rules"]:
        for name in s["primitives"]:
            c = s["curves"][rule]["effect_error_cm"][name]
            ok = np.isfinite(np.asarray(c["mean"], float))
            assert (np.asarray(c["low"])[ok] <= np.asarray(c["mean"])[ok] + 1e-9).all()
        assert s["overhead"][rule]["physics_s"] > 0
    assert (out / "exploration" / "fig_curves.png").stat().st_size > 0
    assert "## Exploration" in (out / "report.md").read_text()
    row = sweep_point.metrics({5: s})  # a sweep's summary.csv columns
    name = s["primitives"][0]
    assert 0 < row[f"exploration.random.{name}.reaches_random"] <= 1  # its own final, at last
    assert set(row) >= {f"exploration.{rule}.overhead" for rule in s["rules"]}
    assert check(out)[1]  # the stage's artifacts as it wrote them


# 15 s (CI's 20 min): the killed study's resume (in CI) reruns rounds to the same result.
@pytest.mark.slow
def test_the_study_is_deterministic_and_its_own_identity(explored, tmp_path):
    out, _ = explored
    again = tmp_path / "again"
    # Stage I and II copied: only the study runs again, from the same primitives.
    pipeline.run(tiny(*STUDY), again, stages=[1], log=lambda s: None)
    pipeline.run(tiny(*STUDY), again, stages=[5], log=lambda s: None)
    a = _read(out / "exploration" / "summary.json")
    b = _read(again / "exploration" / "summary.json")
    for k in ("curves", "reach", "executions", "development_order"):
        assert json.dumps(a[k]) == json.dumps(b[k]), k
    # Another study on the same primitives leaves stage 1 complete for its config.
    more = tiny(*STUDY, "exploration.seeds=1")
    done = pipeline.run(more, again, stages=[1, 5], resume=True, log=lambda s: None)
    assert done[5]["seeds"] == 1


def test_the_study_needs_stage_one(tmp_path):
    with pytest.raises(ValueError, match="needs stage 1's primitives"):
        pipeline.run(tiny(*STUDY), tmp_path / "empty", stages=[5], log=lambda s: None)


def test_label_entropy_against_numpy():
    rng = np.random.default_rng(3)
    cand, done = rng.normal(size=(40, 4)), rng.normal(size=(25, 4))
    labels = rng.integers(0, 3, 25)
    got = stage1_active.label_entropy(cand, done, labels, 5)
    d = ((cand[:, None] - done[None]) ** 2).sum(-1)
    want = []
    for row in d:
        p = np.bincount(labels[np.argsort(row)[:5]], minlength=3) / 5
        want.append(-(p[p > 0] * np.log2(p[p > 0])).sum() / np.log2(5))
    np.testing.assert_allclose(got, want, atol=1e-5)
    assert (stage1_active.label_entropy(cand, done, np.zeros(25, int), 5) == 0).all()


def test_merged_rounds_have_one_explore_calls_layout():
    a = {"rerun_of": np.array([-1, -1, 0]), "x": np.array([0, 1, 10])}
    b = {"rerun_of": np.array([-1, -1, -1, 1, 2]), "x": np.array([2, 3, 4, 13, 14])}
    m = stage1_active._merged(a, b)
    assert m["x"].tolist() == [0, 1, 2, 3, 4, 10, 13, 14]
    assert m["rerun_of"].tolist() == [-1, -1, -1, -1, -1, 0, 3, 4]


def test_stage1_random_rounds_end_at_stage1s_own_primitives(explored):
    out, _ = explored
    kinds = sorted({kind_of(p["name"]) for p in _read(out / "stage1" / "primitives.json")})
    s = _read(out / "exploration" / "summary.json")["stage1"]
    seed0 = s["rules"]["random"]["seeds"][0]
    assert seed0["seed"] == 0 and seed0["history"][-1]["swipes"] == tiny().stage1.n
    assert seed0["history"][-1]["kinds"] == kinds
    assert set(s["rules"]) == {"random", "active"}
    assert all(len(r["seeds"]) == 2 for r in s["rules"].values())


def test_stage1_explored_actively_chooses_its_swipes(tmp_path):
    cfg = tiny("stage1.explore=active", "stage1.active.batch=4")
    swipes, history = stage1_active.active_swipes(cfg)
    assert len(swipes) == cfg.stage1.n and [h["swipes"] for h in history] == [4, 8]
    random_swipes, _ = stage1_active.active_swipes(cfg, "random")
    # round 0 is the sampler's for both; the active round is chosen, not the sampler's
    np.testing.assert_array_equal(swipes.params.target[:4], random_swipes.params.target[:4])
    assert not np.allclose(swipes.params.target[4:], random_swipes.params.target[4:])
    with pytest.raises(ValueError, match="rule must be one of"):
        stage1_active.active_swipes(cfg, "greedy")
    with pytest.raises(ValueError, match="pass them as swipes="):
        explore(cfg)  # the module below the rounds does not choose them itself
    # The run's Stage I explores the swipes the rounds chose.
    pipeline.run(cfg, tmp_path / "run", stages=[1], log=lambda s: None)
    d = np.load(tmp_path / "run" / "stage1" / "explore" / "explore.npz")
    first = d["rerun_of"] < 0
    np.testing.assert_allclose(d["target"][first], swipes.params.target, atol=1e-6)


class _Killed(Exception):
    """The study stopped mid-way, as a kill would stop it."""


class _Memory:
    """A checkpoint in memory, through JSON as the file's is, that kills the study after
    its ``kill_after``-th save."""

    def __init__(self, kill_after=None):
        self.saved, self.saves, self.kill_after = None, 0, kill_after

    def save(self, state, arrays):
        self.saved = (json.loads(json.dumps(state)), {k: np.array(v) for k, v in arrays.items()})
        self.saves += 1
        if self.saves == self.kill_after:
            raise _Killed

    def load(self):
        return self.saved


def test_a_killed_study_resumes_to_the_same_result(explored):
    out, _ = explored
    cfg = tiny(*STUDY, "exploration.rounds=3", "exploration.seeds=1")
    prims = _read(out / "stage1" / "primitives.json")
    whole, _, _ = exploration_study.run_study(cfg, prims, lambda s: None)
    memory = _Memory(kill_after=1)
    with pytest.raises(_Killed):
        exploration_study.run_study(cfg, prims, lambda s: None, memory)
    lines = []
    again, _, _ = exploration_study.run_study(cfg, prims, lines.append, memory)
    assert any("resuming after round 1" in line for line in lines)
    for k in ("curves", "reach", "executions", "development_order", "stage1"):
        assert json.dumps(again[k]) == json.dumps(whole[k]), k  # (NaN: a seed without rows)


def test_the_rounds_file_keeps_one_configs_state(tmp_path):
    from devjax.run.exploration import RoundsFile
    from devjax.run.rundir import RunDir

    rd = RunDir(tmp_path / "r", config.to_dict(tiny(*STUDY)))
    f = RoundsFile(rd)
    assert f.load() is None
    f.save({"runs": [1, 2]}, {"run0__x": np.arange(3)})
    state, arrays = f.load()
    assert state == {"runs": [1, 2]} and arrays["run0__x"].tolist() == [0, 1, 2]
    other = RoundsFile(rd)
    other.digest = "another study's"
    assert other.load() is None  # another study's rounds: it starts over
    f.path.write_bytes(b"not an npz")
    assert f.load() is None
