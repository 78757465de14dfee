"""The symbolic human state and actions of the set-table task, from a recording's segmentation.

State (11 entries; the counts are of the *task's* objects, the ones the segment moves)::

    (cups on table, cups on big_shelf, cups on small_shelf,
     plates on table, plates on big_shelf, plates on small_shelf,
     jug/bowl on table, jug/bowl on big_shelf, jug/bowl on small_shelf,
     human position, carried kind)

"shelf 1" of the paper is the big shelf (MoGaze ``laiva_shelf``), "shelf 2" the small shelf
(``vesken_shelf``). The paper's state lists eight counts (no plates on shelf 2: in MoGaze the
plates stand on the big shelf) plus the human position, and its own example tuples have one
entry more than that list, which we read as what the human carries (``""``, ``cup``, ``plate`` or
``jugbowl``): a pick / place domain needs it. We also count plates on the small shelf, because
the generated dataset puts some there when it clears the table; with MoGaze's plates that count
stays 0. The position is a location or ``elsewhere`` (outside every area circle, e.g. at the start).

Actions (7): ``go_table``, ``go_big_shelf``, ``go_small_shelf`` (always valid; going where one
already is is the no-op "stay"), ``pick_cup`` / ``pick_plate`` / ``pick_jugbowl`` (hands free, the
kind present at the human's location), ``place`` (the carried kind put down where the human is). Transitions are deterministic (a successor table).

The task's goal is the segment's final distribution of its objects (for a set-table stretch:
everything on the table) with free hands.

Features of a state (:data:`FEATURES`), all independent of the number of objects so that one
reward carries over from one-person to two- and three-person tasks: per kind the fraction of
the kind's objects at goal locations; per kind "carrying it"; "at" each location; "carrying
something that the current location still lacks"; "hands free at a location holding something
that belongs elsewhere"; "goal reached".
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from lgpjax.data import format as fmt
from lgpjax.data.records import Recording
from lgpjax.data.segments import TaskSegment
from lgpjax.data.timelines import object_location_timeline
from lgpjax.geometry.scene import Scene
from predict.errors import PredictError
from predict.poses import pelvis_positions

LOCATIONS: tuple[str, ...] = ("table", "big_shelf", "small_shelf")
ELSEWHERE = "elsewhere"
POSITIONS: tuple[str, ...] = LOCATIONS + (ELSEWHERE,)
KINDS: tuple[str, ...] = ("cup", "plate", "jugbowl")
KIND_LOCATIONS: dict[str, tuple[str, ...]] = {kind: LOCATIONS for kind in KINDS}
ACTIONS: tuple[str, ...] = (
    "go_table", "go_big_shelf", "go_small_shelf", "pick_cup", "pick_plate", "pick_jugbowl", "place",
)
GO_ACTIONS = {f"go_{loc}": loc for loc in LOCATIONS}
PICK_ACTIONS = {f"pick_{kind}": kind for kind in KINDS}
FEATURES: tuple[str, ...] = (
    "cups_at_goal", "plates_at_goal", "jugbowl_at_goal",
    "carry_cup", "carry_plate", "carry_jugbowl",
    "at_table", "at_big_shelf", "at_small_shelf",
    "carry_where_needed", "free_where_surplus", "goal_reached",
)


def object_kind(obj: str) -> str:
    """``cup_red -> cup``, ``plate_blue -> plate``, ``jug`` / ``bowl -> jugbowl``."""
    head = obj.split("_")[0]
    if head in ("cup", "plate"):
        return head
    if obj in ("jug", "bowl"):
        return "jugbowl"
    raise PredictError(f"unknown object {obj!r}; known: {', '.join(fmt.MOVABLE_OBJECTS)}")


@dataclass(frozen=True)
class HumanState:
    """One symbolic state: ``counts[kind][location]`` of the task's objects, position, carried kind."""

    counts: tuple[tuple[int, ...], ...]  # per KINDS, per KIND_LOCATIONS[kind]
    position: str
    carrying: str  # "" or a kind

    def as_tuple(self) -> tuple:
        """The 11-entry tuple of the module docstring."""
        return tuple(c for per_kind in self.counts for c in per_kind) + (self.position, self.carrying)

    def count(self, kind: str, location: str) -> int:
        k = KINDS.index(kind)
        locs = KIND_LOCATIONS[kind]
        return self.counts[k][locs.index(location)] if location in locs else 0


@dataclass(frozen=True)
class TaskInstance:
    """A set-table (or clear-table) task as the policy sees it.

    Attributes:
      objects: the task's objects (those the segment moves).
      initial: object -> location at the start.
      goal: object -> location at the end.
      position: the human's position at the start (a location or ``elsewhere``).
      recording, start, end: where it comes from (120 Hz frames, end inclusive); "" / -1 if synthetic.
      held: the task object the human carries at the start ("" for none; its ``initial`` entry is
        ignored): a prediction made in the middle of a carry starts in a carrying state.
    """

    objects: tuple[str, ...]
    initial: dict[str, str]
    goal: dict[str, str]
    position: str
    recording: str = ""
    start: int = -1
    end: int = -1
    held: str = ""

    def __post_init__(self) -> None:
        if self.held and self.held not in self.objects:
            raise PredictError(f"task {self.recording}:{self.start}: held object {self.held!r} is not a task object")
        for obj in self.objects:
            kind = object_kind(obj)
            for which, where in (("initial", self.initial), ("goal", self.goal)):
                if which == "initial" and obj == self.held:
                    continue
                loc = where.get(obj)
                if loc not in KIND_LOCATIONS[kind]:
                    raise PredictError(
                        f"task {self.recording}:{self.start}: {which} location of {obj} is {loc!r}; a {kind} "
                        f"must be on one of {', '.join(KIND_LOCATIONS[kind])}")
        if self.position not in POSITIONS:
            raise PredictError(f"task {self.recording}:{self.start}: human position {self.position!r} "
                               f"is not one of {', '.join(POSITIONS)}")

    @property
    def totals(self) -> tuple[int, int, int]:
        """Objects per kind (cups, plates, jug/bowl)."""
        kinds = [object_kind(o) for o in self.objects]
        return tuple(kinds.count(k) for k in KINDS)  # type: ignore[return-value]

    def _counts(self, where: dict[str, str], skip: str = "") -> tuple[tuple[int, ...], ...]:
        out = []
        for kind in KINDS:
            locs = [where[o] for o in self.objects if object_kind(o) == kind and o != skip]
            out.append(tuple(locs.count(loc) for loc in KIND_LOCATIONS[kind]))
        return tuple(out)

    def initial_state(self) -> HumanState:
        """The start state: the resting objects' counts, the position and the carried kind (``held``)."""
        carrying = object_kind(self.held) if self.held else ""
        return HumanState(self._counts(self.initial, self.held), self.position, carrying)

    def goal_counts(self) -> tuple[tuple[int, ...], ...]:
        return self._counts(self.goal)

    def horizon(self, slack: int) -> int:
        """MDP horizon ``4 k + slack`` for k objects."""
        return 4 * len(self.objects) + int(slack)


def _compositions(n: int, parts: int):
    """All tuples of ``parts`` non-negative ints summing to ``n``."""
    for cut in itertools.combinations(range(n + parts - 1), parts - 1):
        edges = (-1,) + cut + (n + parts - 1,)
        yield tuple(edges[i + 1] - edges[i] - 1 for i in range(parts))


def apply_action(state: HumanState, action: str) -> HumanState | None:
    """The successor of ``state`` under ``action``, or None when the action is not applicable."""
    if action in GO_ACTIONS:
        return HumanState(state.counts, GO_ACTIONS[action], state.carrying)
    pos = state.position
    if action in PICK_ACTIONS:
        kind = PICK_ACTIONS[action]
        if state.carrying or pos not in KIND_LOCATIONS[kind] or state.count(kind, pos) == 0:
            return None
        delta = -1
    elif action == "place":
        kind = state.carrying
        if not kind or pos not in KIND_LOCATIONS[kind]:
            return None
        delta = +1
    else:
        raise PredictError(f"unknown action {action!r}; known: {', '.join(ACTIONS)}")
    k, i = KINDS.index(kind), KIND_LOCATIONS[kind].index(pos)
    counts = list(map(list, state.counts))
    counts[k][i] += delta
    return HumanState(tuple(map(tuple, counts)), pos, kind if delta < 0 else "")


@dataclass
class TaskMDP:
    """Every state with the task's object totals, the deterministic transitions and the features.

    Attributes:
      instance: the task.
      states: all states (index = position in the list).
      successor: ``int [S, A]``; ``successor[s, a]`` is the next state (``s`` itself where invalid).
      action_mask: ``bool [S, A]``.
      features: ``float [S, len(FEATURES)]``.
      goal: ``bool [S]``, the goal states.
    """

    instance: TaskInstance
    states: list[HumanState]
    successor: np.ndarray
    action_mask: np.ndarray
    features: np.ndarray
    goal: np.ndarray

    @cached_property
    def index(self) -> dict[HumanState, int]:
        return {s: i for i, s in enumerate(self.states)}

    @property
    def n_states(self) -> int:
        return len(self.states)

    def state_index(self, state: HumanState) -> int:
        try:
            return self.index[state]
        except KeyError:
            raise PredictError(f"state {state.as_tuple()} is not a state of this task") from None

    def step(self, s: int, action: str) -> int:
        """Index of the successor; an inapplicable action raises :class:`PredictError`."""
        a = ACTIONS.index(action)
        if not self.action_mask[s, a]:
            raise PredictError(f"action {action} is not applicable in state {self.states[s].as_tuple()}")
        return int(self.successor[s, a])


def _features(state: HumanState, totals: tuple[int, ...], goal: tuple[tuple[int, ...], ...]) -> np.ndarray:
    f = np.zeros(len(FEATURES))
    for k, kind in enumerate(KINDS):
        if totals[k]:
            f[k] = sum(min(c, g) for c, g in zip(state.counts[k], goal[k])) / totals[k]
    if state.carrying:
        f[3 + KINDS.index(state.carrying)] = 1.0
    if state.position in LOCATIONS:
        f[6 + LOCATIONS.index(state.position)] = 1.0
    pos = state.position
    if state.carrying and pos in KIND_LOCATIONS[state.carrying]:
        k = KINDS.index(state.carrying)
        i = KIND_LOCATIONS[state.carrying].index(pos)
        f[9] = float(state.counts[k][i] < goal[k][i])
    if not state.carrying and pos in LOCATIONS:
        f[10] = float(any(
            pos in KIND_LOCATIONS[kind]
            and state.count(kind, pos) > goal[k][KIND_LOCATIONS[kind].index(pos)]
            for k, kind in enumerate(KINDS)))
    f[11] = float(not state.carrying and state.counts == goal)
    return f


@functools.lru_cache(maxsize=64)
def _structure(totals: tuple[int, ...], goal: tuple[tuple[int, ...], ...]):
    """States, successor table, mask, features and goal flags of every task with these totals and goal counts
    (the instance only adds its start state); cached, as many tasks share them."""
    per_kind_free = [list(_compositions(n, len(KIND_LOCATIONS[k]))) for n, k in zip(totals, KINDS)]
    per_kind_held = [list(_compositions(n - 1, len(KIND_LOCATIONS[k]))) if n else [] for n, k in zip(totals, KINDS)]
    states: list[HumanState] = []
    for carrying in ("",) + KINDS:
        options = [per_kind_held[k] if kind == carrying else per_kind_free[k] for k, kind in enumerate(KINDS)]
        if carrying and not totals[KINDS.index(carrying)]:
            continue
        for counts in itertools.product(*options):
            for pos in POSITIONS:
                states.append(HumanState(tuple(counts), pos, carrying))
    index = {s: i for i, s in enumerate(states)}
    S, A = len(states), len(ACTIONS)
    successor = np.tile(np.arange(S)[:, None], (1, A))
    mask = np.zeros((S, A), bool)
    features = np.zeros((S, len(FEATURES)))
    for i, s in enumerate(states):
        for a, action in enumerate(ACTIONS):
            nxt = apply_action(s, action)
            if nxt is not None:
                successor[i, a] = index[nxt]
                mask[i, a] = True
        features[i] = _features(s, totals, goal)
    is_goal = features[:, FEATURES.index("goal_reached")] > 0
    for array in (successor, mask, features, is_goal):
        array.setflags(write=False)
    return tuple(states), index, successor, mask, features, is_goal


def build_mdp(instance: TaskInstance) -> TaskMDP:
    """Enumerate the task's states (all distributions of its objects, positions, carried kinds)."""
    states, index, successor, mask, features, is_goal = _structure(instance.totals, instance.goal_counts())
    mdp = TaskMDP(instance, list(states), successor, mask, features, is_goal)
    mdp.__dict__["index"] = index  # the cached lookup (cached_property storage)
    return mdp


# ---------------------------------------------------------------- from recordings

def human_position(scene: Scene, point: np.ndarray) -> str:
    """The location whose area circle holds the pelvis ``point`` (nearest centre), else ``elsewhere``."""
    loc = scene.location_at(point)
    return ELSEWHERE if loc is None else loc


def _pelvis_at(recording: Recording, frame: int) -> np.ndarray:
    """The pelvis ``(x, y)`` at one frame (``HUMAN_COLUMNS`` order, as the loader returns it)."""
    return pelvis_positions(recording.human[[frame]], recording.fixed_offsets)[0]


def _object_location(recording: Recording, scene: Scene, obj: str, frame: int, what: str) -> str:
    loc = object_location_timeline(recording, scene, (obj,), np.array([frame]))[obj][0]
    if not loc:
        raise PredictError(
            f"recording {recording.name}, frame {frame}: {obj} ({what}) lies in no location's area circle")
    return str(loc)


def task_instance(recording: Recording, segment: TaskSegment, scene: Scene) -> TaskInstance:
    """The task of ``segment``: its objects where they rest at its first frame and at its last.

    The goal location of an object is where its last carry of the segment ends. An object outside
    every area circle raises :class:`PredictError` naming the recording, frame and object.
    """
    if not segment.objects:
        raise PredictError(f"segment {segment.recording}:{segment.start} ({segment.task}) carries no objects")
    initial, goal = {}, {}
    for obj in segment.objects:
        mine = [c for c in segment.carries if c.obj == obj]
        initial[obj] = _object_location(recording, scene, obj, mine[0].start, "before its first carry")
        goal[obj] = _object_location(recording, scene, obj, mine[-1].end, "after its last carry")
    position = human_position(scene, _pelvis_at(recording, segment.start))
    return TaskInstance(tuple(segment.objects), initial, goal, position, recording.name,
                        int(segment.start), int(segment.end))


def demo_actions(recording: Recording, segment: TaskSegment, scene: Scene) -> list[str]:
    """The segment as symbolic actions: per carry ``go_<source>`` (unless there), ``pick_<kind>``,
    ``go_<target>`` (unless there), ``place``; source and target are where the object rests at the
    carry's first and last frame (the grasp and the release)."""
    position = human_position(scene, _pelvis_at(recording, segment.start))
    actions: list[str] = []
    for carry in segment.carries:
        src = _object_location(recording, scene, carry.obj, carry.start, "at its grasp")
        dst = _object_location(recording, scene, carry.obj, carry.end, "at its release")
        if position != src:
            actions.append(f"go_{src}")
        actions.append(f"pick_{object_kind(carry.obj)}")
        if src != dst:
            actions.append(f"go_{dst}")
        actions.append("place")
        position = dst
    return actions


def strip_stays(actions: list[str], mdp: TaskMDP, s0: int) -> list[str]:
    """``actions`` without the no-op ``go`` to the location the human is already at."""
    out, s = [], s0
    for action in actions:
        nxt = mdp.step(s, action)
        if nxt != s or action not in GO_ACTIONS:
            out.append(action)
        s = nxt
    return out


def strip_cycles(actions: Sequence[str], mdp: TaskMDP, s0: int) -> list[str]:
    """``actions`` without their cycles: whenever the state after action ``j`` equals the state before action
    ``i <= j`` (say an object picked and put back where it was), actions ``i .. j`` are dropped, earliest state
    first. The result passes through no state twice and ends in the same state as ``actions``."""
    states, out = [s0], []
    for action in actions:
        s = mdp.step(states[-1], action)
        if s in states:
            k = states.index(s)
            del states[k + 1:], out[k:]
        else:
            states.append(s)
            out.append(action)
    return out


def task_instance_at(recording: Recording, segment: TaskSegment, scene: Scene, frame: int) -> TaskInstance:
    """The rest of the task of ``segment`` seen at ``frame`` (a prediction made in the middle of the segment).

    Goals as in :func:`task_instance`. The object the human carries at ``frame`` (a carry of the
    segment covering it) is ``held``; every other object is where it rests at ``frame`` (an object
    outside every area circle, e.g. between two frames of a carry, counts at the nearest location).
    The human's position is its pelvis at ``frame``.
    """
    base = task_instance(recording, segment, scene)
    held = next((c.obj for c in segment.carries if c.start <= frame <= c.end), "")
    others = tuple(o for o in segment.objects if o != held)
    where = object_location_timeline(recording, scene, others, np.array([frame])) if others else {}
    initial = {}
    for obj in others:
        loc = str(where[obj][0])
        if loc not in LOCATIONS:
            xy = np.asarray(recording.objects[obj][frame, :2], float)
            loc = min(LOCATIONS, key=lambda name: float(np.linalg.norm(xy - np.asarray(scene.location(name).center))))
        initial[obj] = loc
    position = human_position(scene, _pelvis_at(recording, frame))
    return TaskInstance(base.objects, initial, dict(base.goal), position, recording.name, int(frame),
                        int(segment.end), held)
