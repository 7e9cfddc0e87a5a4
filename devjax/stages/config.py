"""What a ``devjax run`` (and a ``devjax explore``) is made of: the typed config of every
stage, with every default.

``configs/paper.yaml`` is the paper's setting; a YAML file states only what differs from
these defaults (devjax/run/config.py maps it onto them and checks it).
"""

from __future__ import annotations

import dataclasses

from devjax.engine.backend import BACKENDS
from devjax.perception.camera import CameraConfig, check_sees_table
from devjax.perception.features import PerceptionConfig
from devjax.stages.predictors import IN_HAND_EFFECTS
from devjax.stages.sequences import HELD_POSITIONS, IN_HAND_OFFSETS
from devjax.stages.stage3.imitate import ImitationSettings
from devjax.stages.stage3.success import TaskSuccess
from devjax.stages.stage3.tutor import DemoStyle
from devjax.stages.stage3.tutors import TutorRule
from devjax.world.objects import STAGE2_OBJECTS, ObjectSpec, get_object, random_objects
from devjax.world.sampler import Stage1Sampler
from devjax.world.scene import WorldConfig
from kernels.svm import SOLVERS as ML_SOLVERS
from kernels.xmeans import CRITERIA as XMEANS_CRITERIA

CHANNELS = ("visibility", "position", "raw", "compact", "dtw")
ZONES = ("separate", "merged")
ML_BACKENDS = ("jax", "sklearn")
SIGNATURE_SETS = ("all", "representatives")
EXPLORE_MODES = ("random", "active")
# Active exploration's rules (stages/stage2/active.py): random picks, the affordance SVM's
# margin, the affordance committee's vote entropy, the effect committee's spread, both,
# and learning progress per primitive.
ACTIVE_RULES = ("random", "margin", "disagreement", "spread", "combined", "progress")
DETECTORS = ("threshold", "minima")
_IMITATION = ImitationSettings()


@dataclasses.dataclass(frozen=True)
class Stage1ActiveConfig:
    """Stage I's active exploration (stages/stage1_active.py): rounds of ``batch`` swipes;
    the first is the sampler's, each later one chosen from ``candidates`` uniform swipes
    where the executed swipes nearest in the parameters (target and end side: the
    ``neighbours`` nearest) fall in the most different clusters of the channel, kept
    ``diversity`` apart (kernels/acquisition.py ``select_diverse``, ``radius`` in the
    parameters scaled to [-1, 1]).
    """

    batch: int = 8
    candidates: int = 4096
    neighbours: int = 5
    diversity: float = 0.5
    radius: float = 0.5

    def __post_init__(self) -> None:
        for name in ("batch", "candidates", "neighbours"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"active.{name} must be an integer >= 1, got {value!r}")
        if self.neighbours < 2:
            raise ValueError(f"active.neighbours must be >= 2, got {self.neighbours}")
        if not self.diversity >= 0 or not self.radius > 0:
            raise ValueError("active.diversity must be >= 0 and active.radius > 0")


@dataclasses.dataclass(frozen=True)
class Stage1Config:
    """Stage I: exploration of the swipe on one object, clustering, behaviour primitives.

    Attributes:
      n: swipes (the paper: 64); every one that closes the hand is re-run opening it.
      object: the object explored (library name).
      channel: the channel whose clusters become the primitives (the paper: compact).
      zones: ``separate`` palm and finger contact bits (the paper), or ``merged`` into one
        bit (the Discussion's test: one tactile zone).
      kmax: X-means' largest number of clusters; criterion: ``bic``, ``mndl``,
        ``bic_pyclustering`` (kernels/xmeans.py: the BIC as pyclustering scores it) or
        ``weka`` (Weka's XMeans, the paper's tool: kernels/xmeans_weka.py).
      kmin: clusters X-means starts from (None: 1, or Weka's 2 for ``weka``).
      full_search: X-means goes on splitting past the first round without a split and
        keeps the best model met (Pelleg & Moore); false stops at that round, as
        pyclustering does (not used by ``weka``).
      max_rounds: ``weka``: improve-structure rounds at most (Weka's -I; 1, its default,
        takes 2 start centres to at most 4).
      weka_seed: ``weka``: replay the draws of Weka's own ``java.util.Random(weka_seed)``
        (10 is Weka's default seed: the run then clusters as Weka at its defaults does);
        null draws from the run's seed.
      n_init: X-means restarts, the best whole-model score kept (kernels/xmeans.py).
      compare: also cluster every channel with the uncapped criteria (Weka with 10 rounds
        and at most 20 clusters, the BIC to 20, EM with k by cross-validation) for the
        report (``stage1/criteria.json``); they change nothing downstream.
      dtw_kmax: DTW clustering tries k = 2..dtw_kmax (silhouette).
      dtw_band: Sakoe-Chiba half-width in control steps (None: unconstrained).
      dtw_max_samples: DTW clusters at most this many executions (the first ones): its
        distance matrix grows as N^2 T^2.
      settle_steps: control intervals the scene settles after a swipe.
      batch: worlds per engine call and device (None: the engine's default; a call takes
        batch x devices worlds on the MJX engine, docs/scale.md).
      perceive: run the camera (False leaves out the visibility and position channels and
        the features; on the CPU engine the camera costs less than the physics,
        docs/measured-choices.md, "Perception").
      explore: how the ``n`` swipes are chosen: ``random`` (the paper's stratified sampler)
        or ``active`` (in rounds, where the tactile clusters are least certain:
        stages/stage1_active.py, ``active``'s settings).
      active: Stage I's active exploration.
    """

    n: int = 64
    object: str = "box5"
    channel: str = "compact"
    zones: str = "separate"
    kmax: int = 4
    criterion: str = "weka"
    kmin: int | None = None
    full_search: bool = True
    max_rounds: int = 1
    weka_seed: int | None = 10
    n_init: int = 1
    compare: bool = True
    dtw_kmax: int = 10
    dtw_band: int | None = None
    dtw_max_samples: int = 512
    settle_steps: int = 25
    batch: int | None = None
    perceive: bool = True
    sampler: Stage1Sampler = dataclasses.field(default_factory=Stage1Sampler)
    explore: str = "random"
    active: Stage1ActiveConfig = dataclasses.field(default_factory=Stage1ActiveConfig)

    def __post_init__(self) -> None:
        if self.explore not in EXPLORE_MODES:
            raise ValueError(f"explore must be one of {list(EXPLORE_MODES)}, got {self.explore!r}")
        if isinstance(self.n, bool) or self.n < 1:
            raise ValueError(f"n must be >= 1, got {self.n}")
        get_object(self.object)
        if self.channel not in CHANNELS:
            raise ValueError(f"channel must be one of {list(CHANNELS)}, got {self.channel!r}")
        if not self.perceive and self.channel in ("visibility", "position"):
            raise ValueError(f"channel {self.channel!r} needs perceive: true")
        if self.zones not in ZONES:
            raise ValueError(f"zones must be one of {list(ZONES)}, got {self.zones!r}")
        if self.kmax < 2 or self.dtw_kmax < 2:
            raise ValueError("kmax and dtw_kmax must be >= 2")
        if self.criterion not in XMEANS_CRITERIA:
            raise ValueError(
                f"criterion must be one of {list(XMEANS_CRITERIA)}, got {self.criterion!r}"
            )
        if self.kmin is not None and not 1 <= self.kmin <= self.kmax:
            raise ValueError(f"kmin must be null or in 1..kmax ({self.kmax}), got {self.kmin}")
        if self.max_rounds < 1 or self.n_init < 1:
            raise ValueError("max_rounds and n_init must be >= 1")
        if self.dtw_band is not None and self.dtw_band < 0:
            raise ValueError("dtw_band must be null or >= 0")
        if self.dtw_max_samples < 2:
            raise ValueError("dtw_max_samples must be >= 2")
        if self.settle_steps < 0 or (self.batch is not None and self.batch < 1):
            raise ValueError("settle_steps must be >= 0 and batch null or >= 1")


@dataclasses.dataclass(frozen=True)
class ActiveConfig:
    """Active exploration in Stage II (issue 51; stages/stage2/active.py): rounds of
    ``batch`` executions, each round's chosen from candidates (placement, primitive, end)
    by what the current learners know least.

    Attributes:
      rule: how candidates are scored: ``random`` (uniform picks from the same candidates),
        ``margin`` (closeness to the affordance SVM's boundary), ``disagreement`` (the
        affordance committee's vote entropy), ``spread`` (the effect committee's spread of
        predicted displacement, times the committee's share of success votes: a failure
        teaches the effect predictor nothing), ``combined`` (the last two, each over its
        round's largest), ``progress`` (each primitive's share of the batch by the drop of
        its prediction error on its newest executions over the last rounds, a ``floor``
        for each; ``combined`` within a primitive).
      batch: executions a round; the first round is random.
      members: the committees' bootstrap members.
      placements: perceived placements of each object in the candidate pool.
      ends: random ends drawn per placement and primitive each round (candidates a round:
        objects x placements x primitives x ends).
      diversity: the weight of the distance bonus that keeps a batch from near-copies
        (kernels/acquisition.py ``select_diverse``; scores are in [0, 1]); radius: where the
        bonus saturates, in standardised inputs.
      window: learning progress's window of rounds; floor: the least share of the batch
        each primitive gets under ``progress``.
      cv_growth: the hyper-parameters are chosen again by the learners' grouped CV once a
        primitive's rows have grown by this factor since the last choice (between, the
        models refit at the last choice): CV every round is most of a round's cost.
    """

    rule: str = "combined"
    batch: int = 36
    members: int = 5
    placements: int = 8
    ends: int = 16
    diversity: float = 0.5
    radius: float = 2.0
    window: int = 2
    floor: float = 0.2
    cv_growth: float = 1.5

    def __post_init__(self) -> None:
        if self.rule not in ACTIVE_RULES:
            raise ValueError(f"rule must be one of {list(ACTIVE_RULES)}, got {self.rule!r}")
        for name in ("batch", "members", "placements", "ends", "window"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if self.members < 2:
            raise ValueError(f"members must be >= 2 (a committee), got {self.members}")
        if not self.diversity >= 0 or not self.radius > 0:
            raise ValueError("diversity must be >= 0 and radius > 0")
        if not 0 <= self.floor <= 1:
            raise ValueError(f"floor must be in [0, 1], got {self.floor}")
        if not self.cv_growth >= 1:
            raise ValueError(f"cv_growth must be >= 1, got {self.cv_growth}")


@dataclasses.dataclass(frozen=True)
class Stage2Config:
    """Stage II: the primitives on many objects; affordance detectors and effect predictors.

    Attributes:
      objects: library objects of the set (names).
      random_objects: further objects drawn from the library's span (objects.random_objects:
        random box and sphere sizes, cylinders, yaws, masses), after the library ones; the
        set needs at least ``test_objects + 2`` objects in all.
      object_seed: the seed of the random objects (its own, so that runs of different
        seeds can share one object set).
      affordance_trials: executions of each primitive on each object (Stage II.a), each at
        a random placement, with the primitive's Stage I parameters.
      effect_trials: executions of each primitive on each object with a random ``end``
        (Stage II.b).
      end_reach: (min, max) length in metres of the end's horizontal offset from the
        target; its direction is uniform all around.
      end_height: (min, max) the end's height above the object's centre, metres, uniform
        (Stage II.b's ends are three-dimensional: a grasp can lift and carry); None keeps
        the primitive's own end height (horizontal ends only).
      in_hand_trials: executions of each primitive on each object that start with the
        object already in the hand (Stage II.b): the grasp primitive picks it up first,
        then the primitive runs from there with a random end (stages/sequences.py's rules
        for a held object); 0 for none. Needs a grasp primitive from Stage I.
      in_hand_end_height: (min, max) the end's height in those executions, above the
        hand (``in_hand_offsets: hand``) or the held object's centre (``object``); negative:
        lowered towards the table, a put-down. None: as ``end_height``.
      in_hand_end_reach: (min, max) length (m) of those ends' horizontal offset from the
        hand (``in_hand_offsets: hand``; ``object``: ``end_reach`` from the target).
      in_hand_offsets: where a step on the object in the hand measures its offsets from,
        in Stage II.b and Stage III alike (stages/sequences.py): ``hand``, the hand's
        reference point, the path a straight carry to ``end`` (the contact the ``target``
        makes is made); ``object``, the held object's perceived centre, by way of the
        primitive's ``target`` (the rule before issue 49: the carry dips to the target,
        and the camera's bias on the held object moves the end; docs/stage3.md).
      in_hand_effect: what predicts a primitive's effect on the object in the hand:
        ``own``, its own effect predictor learned from every in-hand execution of that
        primitive (``Predictors.effect_held``; a deviation from the paper, whose eff_b saw
        objects on the table alone: docs/stage3.md), the table's eff_b learned from the
        table's successful executions; ``follow``, the same, learning the displacement
        less the end (the hand's motion, which a held object follows: the robot's
        hand-eye coordination; needs ``in_hand_offsets: hand``); ``shared``, one eff_b
        learned from the successful executions of both (the rule before issue 49).
      test_objects: objects held out of training in every learning-curve split.
      train_sizes: numbers of training objects of the curves (None: 2, 5, 10, 15, 20, then
        50, 100, 200, 500, ..., and every object that is not a test object).
      splits: random object splits per curve point (the paper: 50).
      signatures: the signatures success is judged against: ``all`` primitives of Stage I
        (success: the nearest one is of the executed primitive's kind) or one
        ``representatives`` per kind (the executed ones and no-touch).
      self_padding: the camera's self-filter padding in Stage II (None: the run's camera):
        a tight filter, so that an object held in the hand is seen where it was carried.
      study_object: the object of the Fig. 13 study (end directions all around).
      study_directions, study_reaches: the study's end directions and lengths (m).
      study_heights: the study's end heights above the object's centre (m; None: the
        primitive's own end height).
      batch: worlds per engine call and device (None: the engine's default; a call takes
        batch x devices worlds on the MJX engine, docs/scale.md).
      explore: how Stage II.b's executions with a random end are chosen: ``random`` (the
        paper's: every primitive ``effect_trials`` times on every object) or ``active``
        (as many, in rounds chosen by ``active``: stages/stage2/active.py).
      active: active exploration's settings.
    """

    objects: tuple[str, ...] = STAGE2_OBJECTS
    random_objects: int = 0
    object_seed: int = 0
    affordance_trials: int = 5
    effect_trials: int = 6
    end_reach: tuple[float, float] = (0.03, 0.15)
    end_height: tuple[float, float] | None = (0.0, 0.12)
    in_hand_trials: int = 4
    in_hand_end_height: tuple[float, float] | None = (-0.12, 0.06)
    in_hand_end_reach: tuple[float, float] = (0.0, 0.15)
    in_hand_offsets: str = "hand"
    in_hand_effect: str = "follow"
    test_objects: int = 6
    train_sizes: tuple[int, ...] | None = None
    splits: int = 50
    signatures: str = "all"
    self_padding: float | None = 0.005
    study_object: str = "box6"
    study_directions: int = 16
    study_reaches: tuple[float, ...] = (0.06, 0.12)
    study_heights: tuple[float, ...] | None = (0.02, 0.10)
    batch: int | None = None
    explore: str = "random"
    active: ActiveConfig = dataclasses.field(default_factory=ActiveConfig)

    def __post_init__(self) -> None:
        if self.explore not in EXPLORE_MODES:
            raise ValueError(f"explore must be one of {list(EXPLORE_MODES)}, got {self.explore!r}")
        if len(set(self.objects)) != len(self.objects):
            raise ValueError("objects must not repeat a name")
        for name in self.objects:
            get_object(name)
        try:
            get_object(self.study_object)
        except ValueError as e:
            raise ValueError(f"study_object: {e}") from None
        if isinstance(self.random_objects, bool) or self.random_objects < 0:
            raise ValueError(f"random_objects must be >= 0, got {self.random_objects}")
        if self.test_objects < 1 or self.n_objects < self.test_objects + 2:
            raise ValueError(
                f"need test_objects >= 1 and at least test_objects + 2 objects, got "
                f"{self.test_objects} test objects of {self.n_objects}"
            )
        if self.affordance_trials < 1 or self.effect_trials < 1:
            raise ValueError("affordance_trials and effect_trials must be >= 1")
        lo, hi = self.end_reach
        if not 0 <= lo <= hi <= 0.3:
            raise ValueError(f"end_reach must be 0 <= min <= max <= 0.3 m, got {self.end_reach}")
        if self.end_height is not None:
            if (
                len(self.end_height) != 2
                or not -0.1 <= self.end_height[0] <= self.end_height[1] <= 0.3
            ):
                raise ValueError(
                    f"end_height must be null or -0.1 <= min <= max <= 0.3 m, got {self.end_height}"
                )
        if self.in_hand_end_height is not None and not (
            -0.3 <= self.in_hand_end_height[0] <= self.in_hand_end_height[1] <= 0.3
        ):
            raise ValueError(
                "in_hand_end_height must be null or -0.3 <= min <= max <= 0.3 m, got "
                f"{self.in_hand_end_height}"
            )
        lo, hi = self.in_hand_end_reach
        if not 0 <= lo <= hi <= 0.3:
            raise ValueError(
                f"in_hand_end_reach must be 0 <= min <= max <= 0.3 m, got {self.in_hand_end_reach}"
            )
        if self.in_hand_offsets not in IN_HAND_OFFSETS:
            raise ValueError(
                f"in_hand_offsets must be one of {list(IN_HAND_OFFSETS)}, got "
                f"{self.in_hand_offsets!r}"
            )
        if self.in_hand_effect not in IN_HAND_EFFECTS:
            raise ValueError(f"in_hand_effect must be one of {list(IN_HAND_EFFECTS)}, got "
                             f"{self.in_hand_effect!r}")  # fmt: skip
        if self.in_hand_effect == "follow" and self.in_hand_offsets != "hand":
            raise ValueError("in_hand_effect: follow needs in_hand_offsets: hand (the end is the "
                             f"hand's motion only then), not {self.in_hand_offsets!r}")  # fmt: skip
        if isinstance(self.in_hand_trials, bool) or self.in_hand_trials < 0:
            raise ValueError(f"in_hand_trials must be >= 0, got {self.in_hand_trials}")
        if self.study_heights is not None and (
            not self.study_heights or not all(-0.1 <= h <= 0.3 for h in self.study_heights)
        ):
            raise ValueError("study_heights must be null or heights in [-0.1, 0.3] m")
        most = self.n_objects - self.test_objects
        if self.train_sizes is not None and (
            not self.train_sizes or min(self.train_sizes) < 1 or max(self.train_sizes) > most
        ):
            raise ValueError(f"train_sizes must lie in 1..{most} (objects - test_objects)")
        if self.splits < 1:
            raise ValueError("splits must be >= 1")
        if self.signatures not in SIGNATURE_SETS:
            raise ValueError(f"signatures must be one of {list(SIGNATURE_SETS)}")
        if self.self_padding is not None and not self.self_padding >= 0:
            raise ValueError("self_padding must be null or >= 0")
        if self.study_directions < 3 or not self.study_reaches:
            raise ValueError(
                "the study needs study_directions >= 3 and one of study_reaches at least"
            )
        if not all(0 < r <= 0.3 for r in self.study_reaches):
            raise ValueError("study_reaches must lie in (0, 0.3] m")
        if self.batch is not None and self.batch < 1:
            raise ValueError("batch must be null or >= 1")

    @property
    def n_objects(self) -> int:
        """Objects in the set: the library ones and the random ones."""
        return len(self.objects) + self.random_objects

    def object_specs(self) -> tuple[ObjectSpec, ...]:
        """The object set: the library objects named, then the random ones."""
        specs = tuple(get_object(n) for n in self.objects)
        return specs + random_objects(self.random_objects, self.object_seed)

    @property
    def sizes(self) -> tuple[int, ...]:
        """The learning curves' numbers of training objects."""
        if self.train_sizes is not None:
            return tuple(sorted(set(self.train_sizes)))
        most = self.n_objects - self.test_objects
        # steps of 5 up to 20 (the paper's range), then 50, 100, 200, 500, ...
        steps = {2, 5, 10, 15, 20} | {m * 10**k for k in range(1, 7) for m in (5, 10, 20)}
        return tuple(sorted({m for m in steps if m < most} | {most}))


@dataclasses.dataclass(frozen=True)
class DemoConfig:
    """One kind of demonstration of a task: a name (``naive``, ``motionese``) and the
    tutor's style (stage3/tutor.py)."""

    name: str
    style: DemoStyle = dataclasses.field(default_factory=DemoStyle)


@dataclasses.dataclass(frozen=True)
class TaskConfig:
    """One imitation task (paper Fig. 14): a scene, the object the tutor moves, its goal.

    Attributes:
      name: the task's name.
      objects: the scene's objects (library names); object 0 is the one the tutor moves.
      centres: each object's (x, y) on the table at the start (m, world frame; +y is the
        robot's left, the push direction).
      goal: where the tutor puts object 0, (x, y).
      demos: the kinds of demonstration the task is taught with.
      seeds: demonstrations of each kind (None: stage3.seeds).
      success: the task's outcome, when an imitation has done it (stage3/success.py;
        beside it the summary gives the precise view, the rate within 1-10 cm).
    """

    name: str
    objects: tuple[str, ...]
    centres: tuple[tuple[float, float], ...]
    goal: tuple[float, float]
    demos: tuple[DemoConfig, ...]
    seeds: int | None = None
    success: TaskSuccess = dataclasses.field(default_factory=TaskSuccess)

    def __post_init__(self) -> None:
        if not 1 <= len(self.objects) <= 4:
            raise ValueError(f"task {self.name}: 1 to 4 objects, got {len(self.objects)}")
        for n in self.objects:
            get_object(n)
        if len(self.centres) != len(self.objects):
            raise ValueError(f"task {self.name}: one centre per object")
        if not self.demos or len({d.name for d in self.demos}) != len(self.demos):
            raise ValueError(f"task {self.name}: demonstration kinds must be named uniquely")
        if self.seeds is not None and self.seeds < 1:
            raise ValueError(f"task {self.name}: seeds must be null or >= 1")
        self.success.check_scene(len(self.objects), self.name)


# The paper's first demonstrations (Section IV-C: fast, about 4 s, no pauses, a short low
# path) and motionese (slower, bigger, a rectangle up-over-down with a pause at each corner,
# Figs. 15-16). A tutor's hand trembles by 2 mm.
NAIVE = DemoStyle("arc", duration=4.0, height=0.02, tremor=0.002)
NAIVE_AROUND = DemoStyle("arc", duration=4.0, height=0.10, plane="horizontal", tremor=0.002)
MOTIONESE = DemoStyle("rectangle", duration=7.0, height=0.08, pauses=2, pause_s=1.2,
                      rounding=0.1, tremor=0.002)  # fmt: skip
PAPER_TASKS = (
    # Task 1: move an object to the left (by at least half the demonstrated way).
    TaskConfig("task1", ("box5",), ((0.0, -0.05),), (0.0, 0.05),
               (DemoConfig("naive", NAIVE), DemoConfig("motionese", MOTIONESE)),
               success=TaskSuccess(min_progress=0.5)),
    # Task 2: to the left, next to a second object (4 cm short of it: closer, and the
    # range camera's segmentation may see the two as one, docs/stage3.md).
    TaskConfig("task2", ("box5", "box8"), ((0.0, -0.06), (0.0, 0.15)), (0.0, 0.045),
               (DemoConfig("naive", NAIVE), DemoConfig("motionese", MOTIONESE)),
               success=TaskSuccess(next_to=1)),
    # Task 3: to the other side of a small object, which must stay where it is. The naive
    # tutor goes around it (Fig. 15a); a push to the left would shove it away.
    TaskConfig("task3", ("box5", "box4"), ((0.0, -0.07), (0.0, 0.0)), (0.0, 0.07),
               (DemoConfig("naive", NAIVE_AROUND), DemoConfig("motionese", MOTIONESE)),
               success=TaskSuccess(far_side_of=1)),
)  # fmt: skip


@dataclasses.dataclass(frozen=True)
class Stage3Config:
    """Stage III: imitation of demonstrated tasks with the Stage II predictors.

    Attributes:
      tasks: the tasks, each with its kinds of demonstration.
      seeds: demonstrations (and imitations) per task and kind, where the task names none;
        each draws its placement (``jitter``), the tutor's tremor and the camera's noise.
      jitter: each start arrangement moves as a whole by up to this much in x and y (m,
        uniform).
      frame_rate: the camera's frames per second while the robot watches (the SR-4000
        delivers up to 50).
      depth_noise: the camera's range noise in Stage III (m; the SR-4000's 1 cm), watching
        and imitating.
      speed_threshold: below it (m/s) the demonstrated objects are still.
      pause_s: the pause threshold (s; the paper's 1 s, Section VI).
      smooth_s: the mean filter's width (s).
      move_min: an object whose perceived centre spans less (m) did not move.
      detector: ``threshold`` (the paper's) or ``minima`` (Fig. 20's local minima, each
        a one-frame subgoal) finds the subgoals.
      tolerance: the robot takes a subgoal as reached within this error (m, perceived; the
        task's own goal tolerance).
      max_steps: steps at most towards the goal; subgoal_steps: towards each intermediate
        subgoal (stage3/imitate.py says why one).
      depth, beam: forward chaining's depth and width (depth 1: eq. 7 alone).
      refine: refine each step's end by gradient descent (optax).
      step_cost, min_gain: a plan's penalty per step; the least predicted gain worth a step.
      vis_weight: the error's metres per unit of visibility.
      rings, directions, levels: the grid of ends (planner.end_grid).
      goal_tolerance: success: the moved object within this of its demonstrated goal (m).
      keep_tolerance: success: every other object within this of where it started (m).
      contact_gap: a failure's report: another object displaced while the moved one's path
        came within this (m, centres) of it was shoved by it, else swept by the hand.
      emulation_goals: held-out single-step goals of the goal-emulation study (0: none).
      held_position: where the robot remembers a held object the camera does not see:
        ``hand``, moved with its hand (hand-eye coordination), or ``camera``, where it last
        saw it (stages/sequences.py; the rule before issue 49).
      withdraw_hand: after a step that leaves the hand empty the robot takes its hand out
        of the camera's way before it looks (stages/sequences.py); false: it looks with the
        hand where the step left it (before issue 49: the hand hid the object it had just
        pushed, and the robot stopped).
      oracle_seeds: the first this many demonstrations of each task and kind are imitated
        again by the oracle (stage3/oracle.py: each step chosen by simulating every end of
        the ``exhaustive`` grid from the true state; 0: none).
      exhaustive: (rings, directions, levels) of the study's exhaustive simulation.
      sweep_noise, sweep_tremor, sweep_threshold: the pause detector's sweep (the depth
        noise and the tremor rendered, the speed threshold applied).
      sweep_demos: motionese demonstrations per (noise, tremor) of the sweep (0: none).
      plan_batch: imitations planned at once (each holds its beam search's kernel values:
        0.7 GB with a large Stage II's models; more on a card).
      batch: worlds per engine call and device (None: the engine's default; a call takes
        batch x devices worlds on the MJX engine, docs/scale.md).
    """

    tasks: tuple[TaskConfig, ...] = PAPER_TASKS
    seeds: int = 8
    jitter: float = 0.01
    frame_rate: float = 10.0
    depth_noise: float = 0.01
    speed_threshold: float = 0.02
    pause_s: float = 1.0
    smooth_s: float = 0.5
    move_min: float = 0.03
    detector: str = "threshold"
    # How the robot imitates: the defaults are stage3/imitate.py's (one place).
    tolerance: float = _IMITATION.tolerance
    max_steps: int = _IMITATION.max_steps
    subgoal_steps: int = _IMITATION.subgoal_steps
    depth: int = _IMITATION.depth
    beam: int = _IMITATION.beam
    refine: bool = _IMITATION.refine
    step_cost: float = _IMITATION.step_cost
    min_gain: float = _IMITATION.min_gain
    vis_weight: float = 0.1
    rings: int = 6
    directions: int = 16
    levels: int = 7
    goal_tolerance: float = 0.03
    keep_tolerance: float = 0.02
    contact_gap: float = 0.06
    emulation_goals: int = 6
    oracle_seeds: int = 0
    held_position: str = "hand"
    withdraw_hand: bool = True
    exhaustive: tuple[int, int, int] = (3, 8, 3)
    sweep_noise: tuple[float, ...] = (0.0, 0.01, 0.02)
    sweep_tremor: tuple[float, ...] = (0.0, 0.002, 0.006)
    sweep_threshold: tuple[float, ...] = (0.01, 0.02, 0.04)
    sweep_demos: int = 3
    plan_batch: int = _IMITATION.plan_batch
    batch: int | None = None

    def __post_init__(self) -> None:
        if not self.tasks or len({t.name for t in self.tasks}) != len(self.tasks):
            raise ValueError("tasks must be a non-empty list of uniquely named tasks")
        if min(self.seeds, self.max_steps, self.subgoal_steps, self.depth, self.beam) < 1:
            raise ValueError("seeds, max_steps, subgoal_steps, depth and beam must be >= 1")
        if self.detector not in DETECTORS:
            raise ValueError(f"detector must be one of {list(DETECTORS)}, got {self.detector!r}")
        for name in ("frame_rate", "speed_threshold", "smooth_s", "tolerance", "goal_tolerance",
                     "keep_tolerance", "vis_weight"):  # fmt: skip
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("jitter", "depth_noise", "pause_s", "move_min", "step_cost", "min_gain"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.rings < 2 or self.directions < 3 or self.levels < 1:
            raise ValueError("the grid needs rings >= 2, directions >= 3, levels >= 1")
        r, d, lv = self.exhaustive
        if r < 2 or d < 3 or lv < 1:
            raise ValueError("exhaustive needs rings >= 2, directions >= 3, levels >= 1")
        if self.plan_batch < 1:
            raise ValueError("plan_batch must be >= 1")
        if self.held_position not in HELD_POSITIONS:
            raise ValueError(f"held_position must be one of {list(HELD_POSITIONS)}, got "
                             f"{self.held_position!r}")  # fmt: skip
        if self.emulation_goals < 0 or self.sweep_demos < 0 or self.oracle_seeds < 0:
            raise ValueError("emulation_goals, sweep_demos and oracle_seeds must be >= 0")
        if self.batch is not None and self.batch < 1:
            raise ValueError("batch must be null or >= 1")


@dataclasses.dataclass(frozen=True)
class MLConfig:
    """The learners of Stage II: RBF C-SVC (affordance) and epsilon-SVR (effect), with
    (C, gamma[, epsilon]) chosen by cross-validation grouped by object.

    Inputs are standardised with the training rows' mean and deviation, and SVR targets
    too, so gammas are for unit-variance features and epsilons in target deviations.

    Attributes:
      backend: ``jax`` (the jitted kernels, every split of a curve point in one call) or
        ``sklearn`` (scikit-learn's SVC, SVR and GridSearchCV: the reference).
      compare: also fit both backends at the largest curve point on its first
        ``compare_splits`` splits and report accuracy, error and time of each (with as many
        splits as the curves, the jitted fits are already compiled: their time is warm).
        Off by default: a minute of scikit-learn in every run, for a figure that is the
        benchmark's (``devjax bench svm``); ``ml.compare=true`` brings it back
        (docs/measured-choices.md).
      Cs, gammas, epsilons: the grid.
      folds: cross-validation folds (objects are dealt to folds).
      tol: the solvers' stopping tolerance (libsvm's default 1e-3).
      solver: the jitted kernels' SMO loop, ``xla`` (a while loop) or ``pallas`` (one GPU
        kernel, kernels/svm_pallas.py: at most 4,096 samples a problem, 2,048 for the SVRs;
        interpreted, slowly, on a CPU). The same steps, the same models.
    """

    backend: str = "jax"
    compare: bool = False
    compare_splits: int = 50
    Cs: tuple[float, ...] = (1.0, 10.0, 100.0)
    gammas: tuple[float, ...] = (0.01, 0.05)
    epsilons: tuple[float, ...] = (0.1,)
    folds: int = 5
    tol: float = 1e-3
    solver: str = "xla"

    def __post_init__(self) -> None:
        if self.solver not in ML_SOLVERS:
            raise ValueError(f"solver must be one of {list(ML_SOLVERS)}, got {self.solver!r}")
        if self.backend not in ML_BACKENDS:
            raise ValueError(f"backend must be one of {list(ML_BACKENDS)}, got {self.backend!r}")
        if self.compare_splits < 1:
            raise ValueError("compare_splits must be >= 1")
        for name in ("Cs", "gammas", "epsilons"):
            values = getattr(self, name)
            if not values or not all(v > 0 for v in values):
                raise ValueError(f"{name} must be a non-empty list of values > 0")
        if self.folds < 2:
            raise ValueError("folds must be >= 2")
        if not 0 < self.tol < 1:
            raise ValueError("tol must be in (0, 1)")


@dataclasses.dataclass(frozen=True)
class TeachingConfig:
    """Tutors who learn to teach (``devjax run --stages 4``; stages/stage3/teaching.py).

    Attributes:
      task: the Stage III task taught (one of ``stage3.tasks``; the paper's: task3).
      tutors: tutors of each rule.
      budget: attempts a tutor makes at most (the paper's tutors needed 14-20).
      rules: the populations: each a name, a rule (heuristic, cem, infer) and its
        parameters (stages/stage3/tutors.py ``TutorRule``).
      tremor: every tutor's hand tremor (m).
      robot_pause_s: the robot's pause threshold while it is taught (None: stage3.pause_s):
        the paper's open question (Section VI) is what it does to the teaching.
      robot_depth_noise: its camera's depth noise while it is taught (None:
        stage3.depth_noise).
    """

    task: str = "task3"
    tutors: int = 100
    budget: int = 24
    rules: tuple[TutorRule, ...] = (
        TutorRule("heuristic", "heuristic"),
        TutorRule("cem", "cem"),
        TutorRule("infer", "infer"),
    )
    tremor: float = 0.002
    robot_pause_s: float | None = None
    robot_depth_noise: float | None = None

    def __post_init__(self) -> None:
        if self.robot_pause_s is not None and not 0 < self.robot_pause_s <= 5:
            raise ValueError("robot_pause_s must be null or in (0, 5] s")
        if self.robot_depth_noise is not None and not 0 <= self.robot_depth_noise <= 0.05:
            raise ValueError("robot_depth_noise must be null or in [0, 0.05] m")
        if self.tutors < 1 or self.budget < 1:
            raise ValueError("tutors and budget must be >= 1")
        if not self.rules or len({r.name for r in self.rules}) != len(self.rules):
            raise ValueError("rules must be named uniquely (and there must be one)")
        if not 0 <= self.tremor <= 0.02:
            raise ValueError("tremor must be in [0, 0.02] m")


@dataclasses.dataclass(frozen=True)
class ExplorationConfig:
    """The exploration study (``devjax run --stages 5``; stages/stage2/exploration_study.py):
    random exploration against each active rule at equal budgets, learning curves in
    executions on objects no rule explores.

    Attributes:
      rules: the rules compared (``stage2.active.rule``'s names), all on the same seeds,
        candidates and held-out executions.
      seeds: runs of each rule.
      budget_scale: the budget, in multiples of the paper's Stage II.b executions on the
        training objects (``effect_trials`` x training objects x primitives).
      rounds: rounds each run's budget is spent in (the batch is budget / rounds; the
        other settings are ``stage2.active``'s).
      test_trials: held-out executions of each primitive on each test object (random
        placement and end), the same for every rule of a seed; the test objects are
        ``stage2.test_objects`` drawn per seed.
      plateau: a curve has reached its plateau at the first point after which it stays
        within this share of its whole improvement of its last value (the development
        order).
      stage1: also Stage I's study: the ``stage1.n`` swipes chosen at random (the
        sampler's) and actively (``stage1.active``), seeds ``seed`` to ``seed + seeds - 1``,
        the kinds the clusters name after each round (stages/stage1_active.py).
    """

    rules: tuple[str, ...] = ACTIVE_RULES
    seeds: int = 10
    budget_scale: int = 1
    rounds: int = 10
    test_trials: int = 20
    plateau: float = 0.1
    stage1: bool = True

    def __post_init__(self) -> None:
        bad = [r for r in self.rules if r not in ACTIVE_RULES]
        if not self.rules or bad or len(set(self.rules)) != len(self.rules):
            raise ValueError(f"rules must be distinct names of {list(ACTIVE_RULES)}, got "
                             f"{list(self.rules)}")  # fmt: skip
        for name in ("seeds", "budget_scale", "rounds", "test_trials"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if self.rounds < 2:
            raise ValueError(f"rounds must be >= 2 (the first is random), got {self.rounds}")
        if not 0 < self.plateau < 1:
            raise ValueError(f"plateau must be in (0, 1), got {self.plateau}")


# The recording (devjax/record/) is made from a stage's artifacts after the stage, never
# inside it: with ``enabled`` false nothing of it runs. The section is not part of a run's
# identity (run/rundir.py VIEW_ONLY): recording a finished run runs no stage again.
@dataclasses.dataclass(frozen=True)
class RecordConfig:
    """What a run's rerun recording holds (``record``; devjax/record/).

    Attributes:
      enabled: write ``recording.rrd`` into the run directory (``devjax run --record``).
      all_below: Stage I executions up to which every one is replayed in 3-D; above it, a
        sample of ``per_cluster`` executions of each cluster of the primitives' channel.
      per_cluster: executions of each cluster replayed when Stage I is larger.
      frames: range images (with their segmentation) per replayed execution, evenly spaced
        over the swipe.
      stage2_max: Stage II executions logged per data set (affordance, effect); a seeded
        sample when there are more.
      imitations_max: Stage III imitations logged step by step (the first of each task and
        kind also with its whole demonstration).
    """

    enabled: bool = False
    all_below: int = 100
    per_cluster: int = 8
    frames: int = 3
    stage2_max: int = 2000
    imitations_max: int = 200

    def __post_init__(self) -> None:
        for name in ("all_below", "per_cluster", "frames", "stage2_max", "imitations_max"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
        if self.per_cluster < 1:
            raise ValueError(f"per_cluster must be at least 1, got {self.per_cluster}")


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """One run of the stages. ``seed`` is the only source of randomness."""

    seed: int = 0
    backend: str = "auto"
    # How many of JAX's devices the batched work is split over: the MJX engine's worlds,
    # the JAX perception's frames, X-means' points, the SVM grid's splits and gammas
    # (kernels/sharding.py). null: every device JAX sees (all local cards; after
    # jax.distributed.initialize every host's). One by default, as JAX does: the same
    # config gives the same numbers on any machine unless more are asked for (split,
    # they agree to float rounding: docs/scale.md). Not part of the run's identity.
    devices: int | None = 1
    world: WorldConfig = dataclasses.field(default_factory=WorldConfig)
    camera: CameraConfig = dataclasses.field(default_factory=CameraConfig)
    perception: PerceptionConfig = dataclasses.field(default_factory=PerceptionConfig)
    stage1: Stage1Config = dataclasses.field(default_factory=Stage1Config)
    stage2: Stage2Config = dataclasses.field(default_factory=Stage2Config)
    ml: MLConfig = dataclasses.field(default_factory=MLConfig)
    stage3: Stage3Config = dataclasses.field(default_factory=Stage3Config)
    teaching: TeachingConfig = dataclasses.field(default_factory=TeachingConfig)
    exploration: ExplorationConfig = dataclasses.field(default_factory=ExplorationConfig)
    record: RecordConfig = dataclasses.field(default_factory=RecordConfig)

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ValueError(f"seed must be an integer, got {self.seed!r}")
        if self.backend not in BACKENDS:
            raise ValueError(f"backend must be one of {list(BACKENDS)}, got {self.backend!r}")
        if self.devices is not None and (
            isinstance(self.devices, bool) or not isinstance(self.devices, int) or self.devices < 1
        ):
            raise ValueError(f"devices must be a positive integer or null (all), got "
                             f"{self.devices!r}")  # fmt: skip
        if self.stage1.perceive:
            check_sees_table(self.camera, self.world)
