"""A skeleton in time: consecutive phases of fixed length, with optional waits and a final park.

A skeleton ``a_1 .. a_n`` becomes phases of fixed length (``move`` 30 steps, ``pick`` /
``place`` 5 steps at 10 Hz); phase ``i`` covers steps ``t_{i-1} + 1 .. t_i`` (``t_0 = 0``).
Two kinds of *free* phases carry no symbolic action and no waypoint (the robot may go
anywhere the obstacles allow):

* ``wait``: ``w`` idle steps inserted before a move (the timing variants of a search);
* ``park``: after the last action, up to step ``park_until`` (the end of the human's
  forecast), so the planner keeps the robot clear of the human after its own task. Its
  ``location`` is that of the last action (or the one given): the phase ends back on that
  location's limit circle (:mod:`lgpjax.lgp.skeleton_nlp`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from lgpjax.errors import LgpjaxError

Action = Sequence[str]
DEFAULT_DT = 0.1
"""The default planner step (s); a run's is :attr:`lgpjax.lgp.planner.PlannerConfig.dt`."""
FREE_PHASES = ("wait", "park")
"""Phase names without a symbolic action or a waypoint."""


@dataclass(frozen=True)
class PhaseDurations:
    """Phase lengths in planner steps (the paper's: move 30, pick 5, place 5 at 10 Hz)."""

    move: int = 30
    pick: int = 5
    place: int = 5

    def of(self, action: str) -> int:
        try:
            return int(getattr(self, action))
        except AttributeError:
            raise LgpjaxError(f"no phase duration for action {action!r} (known: move, pick, place)") from None


@dataclass(frozen=True)
class Phase:
    """One action (or free phase) in time: steps ``start + 1 .. end`` (``end - start`` steps).

    ``location`` is the action's location (a park phase's: where it ends), None for a wait.
    """

    action: tuple[str, ...]
    location: str | None
    start: int
    end: int

    @property
    def free(self) -> bool:
        """True for a ``wait`` / ``park`` phase (no waypoint, no symbolic action)."""
        return self.action[0] in FREE_PHASES


def action_location(action: Action) -> str:
    """The location an action happens at: ``move L`` -> L, ``pick X L`` / ``place X L`` -> L."""
    name = action[0]
    if name == "move" and len(action) == 2:
        return action[1]
    if name in ("pick", "place") and len(action) == 3:
        return action[2]
    raise LgpjaxError(f"cannot place action {list(action)} in the scene (expected move L, pick X L, place X L)")


def timed_phases(
    skeleton: Sequence[Action],
    durations: PhaseDurations = PhaseDurations(),
    *,
    wait_before: int | None = None,
    wait: int = 0,
    park_until: int | None = None,
    park_at: str | None = None,
) -> list[Phase]:
    """The phases of ``skeleton`` with a ``wait`` of ``wait`` steps before action ``wait_before``
    and a ``park`` phase from the last action's end to ``park_until`` (when it ends later).

    ``phases[-1].end`` is the horizon ``T``. The park phase ends at the last action's location
    (``park_at`` for an empty skeleton, which with ``park_until >= 1`` is one park phase).
    """
    phases, t = [], 0
    for i, action in enumerate(skeleton):
        if wait and i == wait_before:
            phases.append(Phase(("wait",), None, t, t + int(wait)))
            t += int(wait)
        location = action_location(action)
        n = durations.of(action[0])
        if n < 1:
            raise LgpjaxError(f"phase of {list(action)} has {n} steps; need at least 1")
        phases.append(Phase(tuple(str(a) for a in action), location, t, t + n))
        t += n
    if park_until is not None and park_until > t:
        where = phases[-1].location if phases else park_at
        phases.append(Phase(("park",), where, t, int(park_until)))
    if not phases:
        raise LgpjaxError("an empty skeleton has no trajectory")
    return phases


def skeleton_phases(skeleton: Sequence[Action], durations: PhaseDurations = PhaseDurations()) -> list[Phase]:
    """The phases of ``skeleton`` in order (no waits, no park); ``phases[-1].end`` is ``T``."""
    if not skeleton:
        raise LgpjaxError("an empty skeleton has no trajectory")
    return timed_phases(skeleton, durations)


def actions_of(phases: Sequence[Phase]) -> tuple[tuple[str, ...], ...]:
    """The symbolic actions of ``phases`` (free phases left out)."""
    return tuple(p.action for p in phases if not p.free)


def actions_end(phases: Sequence[Phase]) -> int:
    """The end step of the last non-free phase (0 when there is none): the robot's task is done then."""
    return max((p.end for p in phases if not p.free), default=0)


def remaining_phases(phases: Sequence[Phase], elapsed: int) -> tuple[int, int]:
    """``(i, e)``: the first phase that has not ended after ``elapsed`` plan steps, and its steps done."""
    for i, phase in enumerate(phases):
        if phase.end > elapsed:
            return i, max(0, elapsed - phase.start)
    return len(phases), 0


def rebased(phases: Sequence[Phase]) -> list[Phase]:
    """``phases`` moved so that the first starts at step 0."""
    if not phases:
        return []
    s = phases[0].start
    return [Phase(p.action, p.location, p.start - s, p.end - s) for p in phases]


def with_park(phases: Sequence[Phase], park_until: int | None) -> list[Phase]:
    """``phases`` without their park phase, then a park phase up to ``park_until`` when that ends later."""
    kept = [p for p in phases if p.action[0] != "park"]
    old = [p for p in phases if p.action[0] == "park"]
    end = kept[-1].end if kept else (phases[0].start if phases else 0)
    where = kept[-1].location if kept else (old[0].location if old else None)
    if park_until is not None and park_until > end:
        kept.append(Phase(("park",), where, end, int(park_until)))
    return kept
