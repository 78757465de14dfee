"""What the planner knows of the human: positions per planner step, a radius, carried objects.

A :class:`HumanForecast` covers planner steps ``0 .. n_steps - 1`` at ``dt`` (10 Hz),
counted from the moment it was made (step 0 = now). ``positions[k]`` is the human's
pelvis ``(x, y)`` at step ``k``; a step past the last one has *no human* (the
degraded ground truth of the paper's Experiment A ends that way, and a predictor's
horizon ends too). ``carries`` are the intervals of steps during which the human
carries an object (``start <= k <= end``, inclusive), the ``human-carry`` timeline.

The same type comes from the recorded ground truth (``lgpjax.data``) and from a
predictor (``predict``), so the planner has one input for both.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from lgpjax.errors import LgpjaxError

from lgpjax.geometry.scene import HUMAN_RADIUS


class ForecastError(LgpjaxError):
    """A human forecast is malformed (the message names the field)."""


@dataclass(frozen=True)
class CarryInterval:
    """The human carries ``obj`` during planner steps ``start .. end`` (inclusive)."""

    obj: str
    start: int
    end: int


@dataclass(frozen=True)
class HumanForecast:
    """The human over the planner's steps.

    Attributes:
      positions: ``[n_steps, 2]`` float64, pelvis ``(x, y)`` at steps ``0 .. n_steps - 1`` (m).
      radius: radius of the human disc (m).
      carries: carried-object intervals in steps, sorted by start.
      dt: step length (s).
    """

    positions: np.ndarray
    radius: float = HUMAN_RADIUS
    carries: tuple[CarryInterval, ...] = ()
    dt: float = 0.1

    def __post_init__(self) -> None:
        positions = np.array(self.positions, dtype=np.float64)
        if positions.ndim != 2 or positions.shape[1] != 2:
            raise ForecastError(f"HumanForecast.positions must have shape [n_steps, 2], got {list(positions.shape)}")
        if not np.all(np.isfinite(positions)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(positions), axis=1))[0])
            raise ForecastError(f"HumanForecast.positions[{bad}] is not finite: {positions[bad].tolist()}")
        if not (np.isfinite(self.radius) and self.radius >= 0):
            raise ForecastError(f"HumanForecast.radius must be a finite number >= 0, got {self.radius!r}")
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise ForecastError(f"HumanForecast.dt must be > 0, got {self.dt!r}")
        carries = tuple(sorted(self.carries, key=lambda c: (c.start, c.end, c.obj)))
        for c in carries:
            if not (isinstance(c.start, (int, np.integer)) and isinstance(c.end, (int, np.integer))) or c.end < c.start:
                raise ForecastError(f"HumanForecast carry of {c.obj!r}: need integer steps start <= end, got {c.start}..{c.end}")
        positions.setflags(write=False)
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "carries", carries)

    @property
    def n_steps(self) -> int:
        """Number of steps with a human (``len(positions)``)."""
        return int(self.positions.shape[0])

    def present(self, step: int) -> bool:
        """True when the human exists at ``step`` (``0 <= step < n_steps``)."""
        return 0 <= step < self.n_steps

    def position(self, step: int) -> np.ndarray | None:
        """``(x, y)`` at ``step``, or None when no human is there."""
        return self.positions[step] if self.present(step) else None

    def carrying(self, step: int) -> frozenset[str]:
        """Objects carried at ``step``."""
        return frozenset(c.obj for c in self.carries if c.start <= step <= c.end)

    def carried_within(self, first: int, last: int) -> frozenset[str]:
        """Objects carried at some step of ``first .. last`` (inclusive): the look-ahead window."""
        return frozenset(c.obj for c in self.carries if c.start <= last and c.end >= first)

    def shifted(self, steps: int) -> "HumanForecast":
        """The same forecast seen ``steps`` later (step ``steps`` becomes step 0; earlier ones dropped)."""
        if steps < 0:
            raise ForecastError(f"cannot shift a forecast by {steps} < 0 steps")
        carries = tuple(
            CarryInterval(c.obj, max(0, c.start - steps), c.end - steps) for c in self.carries if c.end >= steps
        )
        return HumanForecast(self.positions[steps:], self.radius, carries, self.dt)

    def truncated(self, n_steps: int) -> "HumanForecast":
        """The forecast up to step ``n_steps - 1`` (the human is absent afterwards)."""
        n = max(0, min(int(n_steps), self.n_steps))
        carries = tuple(CarryInterval(c.obj, c.start, min(c.end, n - 1)) for c in self.carries if c.start < n)
        return HumanForecast(self.positions[:n], self.radius, carries, self.dt)

    @staticmethod
    def from_timeline(positions: np.ndarray, carrying: Iterable[Iterable[str]], *, radius: float = HUMAN_RADIUS,
                      dt: float = 0.1) -> "HumanForecast":
        """A forecast from positions and, per step, the set of carried objects (runs become intervals)."""
        per_step = [frozenset(c) for c in carrying]
        if len(per_step) != len(positions):
            raise ForecastError(f"{len(per_step)} carried-object sets for {len(positions)} positions")
        carries: list[CarryInterval] = []
        open_: dict[str, int] = {}
        for k, objs in enumerate(per_step + [frozenset()]):
            for obj in list(open_):
                if obj not in objs:
                    carries.append(CarryInterval(obj, open_.pop(obj), k - 1))
            for obj in objs:
                open_.setdefault(obj, k)
        return HumanForecast(np.asarray(positions, float), radius, tuple(carries), dt)

    def to_json(self) -> dict:
        """JSON-ready record (positions rounded to 1e-4 m)."""
        return {
            "dt": self.dt, "radius": self.radius,
            "positions": np.round(self.positions, 4).tolist(),
            "carries": [{"obj": c.obj, "start": int(c.start), "end": int(c.end)} for c in self.carries],
        }
