"""Tutors who learn to teach (paper Section IV-C, Figs. 17-20): each sees only what a human
tutor saw of the robot's attempt, and changes its next demonstration.

What a tutor sees (``Outcome``, from an attempt's record): whether the robot succeeded,
how far from the goal the object ended, how far the robot moved the other objects, how
high it lifted the object, where the object went after each of the robot's moves (did it
pass the places the tutor stopped at), and whether the tutor's own path was blocked. Not
the robot's parse, plan or predictions.

Three rules (``TutorRule``; each with its parameters in the config, stages/config.py):

- ``heuristic``: from the failure seen: another object shoved or the path blocked -> over
  it, higher and straighter (arc -> triangle -> rectangle, sharper corners, bent up),
  and once the path is a rectangle over it, more and longer pauses (the robot did not
  follow the path); the object not taken through the places the tutor stopped at -> more
  and longer pauses; the goal missed -> slower. A success is repeated.
- ``cem``: a black-box search, the cross-entropy method over the demonstration's six
  parameters (duration, height, shape, pauses, pause length, bend), one sample an
  attempt: the next style is drawn from a Gaussian moved towards the elite of the
  tutor's own attempts so far (scored by the outcome: success, else minus the goal and
  the disturbance errors).
- ``infer``: infers the robot's segmentation rule: it assumes the robot imitates the path
  between the places the tutor stops at, and keeps an interval for the shortest pause the
  robot notices (a pause whose place the robot's object passed through was long enough,
  one it skipped too short), each next pause at the interval's safe end; a shoved object
  makes the path go over it, as the heuristic's does.

Every tutor starts from a naive prior (``naive_style``: the paper's first demonstrations,
about 4 s, a short low arc, no pause). A tutor's state is a plain dict (JSON, for the
teaching loop's checkpoints); its randomness comes from the generator it is given.
"""

from __future__ import annotations

import dataclasses
from typing import Literal, NamedTuple

import numpy as np

from devjax.stages.stage3.tutor import CORNERS, DemoStyle

Rule = Literal["heuristic", "cem", "infer"]
RULES = ("heuristic", "cem", "infer")
SHAPES = ("arc", "triangle", "rectangle")  # from curved to straight with sharp corners
# The CEM's parameters and their bounds: duration (s), height (m), shape (index into
# SHAPES), pauses, pause length (s), bend (>= 0.5: up, else around).
CEM_LOW = np.array([1.5, 0.01, 0.0, 0.0, 0.3, 0.0])
CEM_HIGH = np.array([14.0, 0.15, 2.999, 2.999, 3.0, 1.0])


@dataclasses.dataclass(frozen=True)
class TutorRule:
    """How one kind of tutor learns (a rule and its parameters).

    Attributes:
      name: the population's name in the study.
      rule: ``heuristic``, ``cem`` or ``infer``.
      grow: the heuristic's and infer's height factor when another object was shoved.
      slow: the heuristic's duration factor when the goal was missed.
      pause_step: the heuristic's added pause length (s) when its stops were skipped.
      visit_cm: how near (cm) the robot's object must pass a place the tutor stopped at
        for the tutor to count the stop as imitated.
      elite: the CEM's elite fraction of the attempts so far (at least two).
      smoothing: the CEM's step towards the elite's mean and spread.
      spread: the CEM's initial standard deviations, as fractions of each bound's span.
      min_spread: the CEM's smallest standard deviations, the same way.
      margin: infer's factor on the longest pause known too short (its next guess, until
        a pause is known to be long enough).
    """

    name: str
    rule: str = "heuristic"
    grow: float = 1.5
    slow: float = 1.25
    pause_step: float = 0.4
    visit_cm: float = 3.0
    elite: float = 0.25
    smoothing: float = 0.7
    spread: float = 0.25
    min_spread: float = 0.03
    margin: float = 1.3

    def __post_init__(self) -> None:
        if self.rule not in RULES:
            raise ValueError(f"rule must be one of {list(RULES)}, got {self.rule!r}")
        if not (self.grow > 1 and self.slow > 1 and self.margin > 1):
            raise ValueError("grow, slow and margin must be > 1")
        if not (self.pause_step > 0 and self.visit_cm > 0):
            raise ValueError("pause_step and visit_cm must be > 0")
        if not (0 < self.elite <= 1 and 0 < self.smoothing <= 1):
            raise ValueError("elite and smoothing must be in (0, 1]")
        if not (0 < self.min_spread <= self.spread):
            raise ValueError("0 < min_spread <= spread is needed")


class Outcome(NamedTuple):
    """What a tutor saw of one attempt (lengths in cm).

    Fields:
      success: the robot reached the goal and left the other objects be.
      goal_cm: where the moved object ended, from where the tutor put it.
      others_cm: the largest displacement of another object.
      lifted_cm: the highest the robot lifted the moved object above its start.
      stops_visited: the share of the tutor's stops whose place the robot's object passed
        (within the rule's ``visit_cm``; 1 when the tutor did not stop).
      blocked: the tutor's own path went through another object (not demonstrable).
      moves: the robot's moves.
    """

    success: bool
    goal_cm: float
    others_cm: float
    lifted_cm: float
    stops_visited: float
    blocked: bool
    moves: int


def stop_places(positions: np.ndarray, pauses, dt: float) -> np.ndarray:
    """(P, 3) where the demonstrated object rested in each pause ((start, end) s)."""
    idx = [min(int(round(0.5 * (a + b) / dt)), len(positions) - 1) for a, b in pauses]
    return np.asarray(positions, np.float64)[idx].reshape(-1, 3)


def outcome_of(record: dict, stops: np.ndarray, visit_cm: float) -> Outcome:
    """The outcome a tutor sees from an attempt's record (stage.imitate_all's) and the
    places it stopped at (``stop_places``)."""
    start = np.asarray(record["start"], np.float64)
    ran = [s for s in record["steps"] if s.get("ran") and s.get("truth_after")]
    path = np.array([s["truth_after"][0] for s in ran]).reshape(-1, 3)
    lifted = float(max(path[:, 2].max() - start[0, 2], 0.0)) if len(path) else 0.0
    if len(stops):
        near = (np.linalg.norm(path[None] - stops[:, None], axis=-1).min(axis=1) * 100
                if len(path) else np.full(len(stops), np.inf))  # fmt: skip
        visited = float(np.mean(near <= visit_cm))
    else:
        visited = 1.0
    keep = record.get("keep_error_cm") or [0.0]
    return Outcome(bool(record["success"]), float(record["goal_error_cm"]), float(max(keep)),
                   100 * lifted, visited, record.get("failure") == "demonstration impossible",
                   len(ran))  # fmt: skip


def naive_style(rng: np.random.Generator, tremor: float = 0.002) -> DemoStyle:
    """A first demonstration as the paper's tutors gave it: about 4 s, a short low arc (up
    by 2-5 cm, or around the other object by 6-10 cm), no pause."""
    up = bool(rng.random() < 0.5)
    height = rng.uniform(0.02, 0.05) if up else rng.uniform(0.06, 0.10)
    return DemoStyle("arc", duration=float(rng.uniform(3.5, 4.5)), height=float(height),
                     plane="vertical" if up else "horizontal", pauses=0, tremor=tremor)  # fmt: skip


def style_to_json(style: DemoStyle) -> dict:
    return dataclasses.asdict(style)


def style_from_json(d: dict) -> DemoStyle:
    return DemoStyle(**d)


def _straighter(style: DemoStyle) -> str:
    order = SHAPES.index(style.path) if style.path in SHAPES else 0
    return SHAPES[min(order + 1, len(SHAPES) - 1)]


def _over(style: DemoStyle, grow: float) -> DemoStyle:
    """Over the other object: bent up, higher, one step straighter, sharper."""
    path = _straighter(style)
    height = min(max(style.height, 0.04) * grow, 0.15) if style.plane == "vertical" else 0.06
    return dataclasses.replace(style, path=path, plane="vertical", height=float(height),
                               rounding=style.rounding * 0.5,
                               pauses=min(style.pauses, CORNERS[path]))  # fmt: skip


def _more_pauses(style: DemoStyle, step: float) -> DemoStyle:
    corners = CORNERS[style.path]
    pauses = style.pauses + 1 if (not corners or style.pauses < corners) else style.pauses
    return dataclasses.replace(style, pauses=min(pauses, 4),
                               pause_s=float(min(style.pause_s + step, 3.0)))  # fmt: skip


# --- the heuristic ------------------------------------------------------------------------


def heuristic_next(rule: TutorRule, style: DemoStyle, seen: Outcome) -> DemoStyle:
    """The heuristic tutor's next demonstration after ``style`` was answered by ``seen``."""
    if seen.success:
        return style
    over = style.path == "rectangle" and style.plane == "vertical" and style.height >= 0.08
    if seen.blocked or (seen.others_cm > 2.0 and not over):
        return _over(style, rule.grow)
    if seen.others_cm > 2.0:  # its path already goes over: the robot did not follow it
        return _more_pauses(style, rule.pause_step)
    if style.pauses and seen.stops_visited < 1.0:
        return _more_pauses(style, rule.pause_step)
    slower = dataclasses.replace(style, duration=float(min(style.duration * rule.slow, 14.0)))
    if seen.moves == 0 or not style.pauses:
        return _more_pauses(slower, rule.pause_step)
    return slower


# --- the cross-entropy method -------------------------------------------------------------


def _cem_vector(style: DemoStyle) -> np.ndarray:
    shape = SHAPES.index(style.path) if style.path in SHAPES else 0
    return np.array([style.duration, style.height, shape + 0.5, style.pauses + 0.5,
                     style.pause_s, 1.0 if style.plane == "vertical" else 0.0])  # fmt: skip


def cem_style(x: np.ndarray, tremor: float) -> DemoStyle:
    """The demonstration of a CEM parameter vector (6,) (clipped to the bounds)."""
    x = np.clip(x, CEM_LOW, CEM_HIGH)
    path = SHAPES[int(x[2])]
    corners = CORNERS[path]
    pauses = int(x[3]) if not corners else min(int(x[3]), corners)
    return DemoStyle(path, duration=float(x[0]), height=float(x[1]),
                     plane="vertical" if x[5] >= 0.5 else "horizontal", pauses=pauses,
                     pause_s=float(x[4]), rounding=0.05, tremor=tremor)  # fmt: skip


SUCCESS_SCORE = 100.0


def cem_score(seen: Outcome) -> float:
    """Higher is better: a success above everything, else the errors a tutor sees."""
    if seen.success:
        return SUCCESS_SCORE
    return -(seen.goal_cm + 2.0 * seen.others_cm) - (20.0 if seen.blocked else 0.0)


def cem_init(style: DemoStyle, rule: TutorRule) -> dict:
    span = CEM_HIGH - CEM_LOW
    return {"mean": _cem_vector(style).tolist(), "std": (rule.spread * span).tolist(),
            "samples": [], "scores": []}  # fmt: skip


def cem_update(rule: TutorRule, state: dict, x: np.ndarray, seen: Outcome) -> dict:
    """The tutor's search distribution after the attempt ``x`` was answered by ``seen``."""
    samples = [*state["samples"], np.asarray(x, float).tolist()]
    scores = [*state["scores"], cem_score(seen)]
    n_elite = max(2, int(np.ceil(rule.elite * len(scores))))
    mean, std = np.asarray(state["mean"]), np.asarray(state["std"])
    if len(scores) >= 2:
        elite = np.asarray(samples)[np.argsort(scores, kind="stable")[::-1][:n_elite]]
        span = CEM_HIGH - CEM_LOW
        a = rule.smoothing
        mean = (1 - a) * mean + a * elite.mean(axis=0)
        std = np.maximum((1 - a) * std + a * elite.std(axis=0), rule.min_spread * span)
    return {"mean": mean.tolist(), "std": std.tolist(), "samples": samples, "scores": scores}


def cem_sample(state: dict, rng: np.random.Generator) -> np.ndarray:
    """The next attempt's parameters: the best so far once it succeeded, else a draw."""
    if state["scores"] and max(state["scores"]) >= SUCCESS_SCORE:
        return np.asarray(state["samples"][int(np.argmax(state["scores"]))])
    x = rng.normal(state["mean"], state["std"])
    return np.clip(x, CEM_LOW, CEM_HIGH)


# --- inferring the robot's pause threshold -------------------------------------------------


def infer_init() -> dict:
    return {"too_short": 0.0, "long_enough": None}


def infer_next(rule: TutorRule, state: dict, style: DemoStyle, seen: Outcome
               ) -> tuple[DemoStyle, dict]:  # fmt: skip
    """The inferring tutor's next demonstration and its updated interval for the shortest
    pause the robot notices (``too_short`` < threshold <= ``long_enough``)."""
    state = dict(state)
    if style.pauses:  # what its stops told it about the robot's rule
        if seen.stops_visited >= 1.0:
            le = state["long_enough"]
            state["long_enough"] = style.pause_s if le is None else min(le, style.pause_s)
        elif not seen.blocked:
            state["too_short"] = max(state["too_short"], style.pause_s)
    if seen.success:
        return style, state
    nxt = style
    if seen.blocked or seen.others_cm > 2.0 or not style.pauses:
        # It shows the robot where to go: over the other object, stopping at each corner.
        nxt = _over(style, rule.grow)
        nxt = dataclasses.replace(nxt, pauses=max(CORNERS[nxt.path], 1))
    lo, hi = state["too_short"], state["long_enough"]
    # The shortest pause known to be noticed; until one is, longer than any known too short.
    pause = hi if hi is not None else max(lo * rule.margin, nxt.pause_s, 0.5)
    return dataclasses.replace(nxt, pause_s=float(min(pause, 3.0))), state


# --- one tutor ----------------------------------------------------------------------------


def first(rule: TutorRule, rng: np.random.Generator, tremor: float = 0.002) -> dict:
    """A tutor's state before its first attempt (its naive style drawn)."""
    style = naive_style(rng, tremor)
    state = {"style": style_to_json(style)}
    if rule.rule == "cem":
        state["cem"] = cem_init(style, rule)
        state["x"] = _cem_vector(style).tolist()
    if rule.rule == "infer":
        state["infer"] = infer_init()
    return state


def learn(rule: TutorRule, state: dict, seen: Outcome, rng: np.random.Generator) -> dict:
    """The tutor's state after its attempt (``state['style']``) was answered by ``seen``:
    the next attempt's style in ``state['style']``."""
    style = style_from_json(state["style"])
    out = dict(state)
    if rule.rule == "heuristic":
        out["style"] = style_to_json(heuristic_next(rule, style, seen))
    elif rule.rule == "cem":
        cem = cem_update(rule, state["cem"], np.asarray(state["x"]), seen)
        x = cem_sample(cem, rng)
        out.update(
            cem=cem, x=np.asarray(x).tolist(), style=style_to_json(cem_style(x, style.tremor))
        )
    else:
        nxt, inferred = infer_next(rule, state["infer"], style, seen)
        out.update(style=style_to_json(nxt), infer=inferred)
    return out
