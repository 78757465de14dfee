"""Symbol deduction: the facts of a geometric snapshot.

With ``c_L`` and ``r_L`` the centre and area radius of location ``L``:

* ``(agent-at L)`` when ``||robot_xy - c_L|| <= r_L`` (the nearest centre wins
  when area circles overlap);
* ``(on X L)`` when object ``X`` is carried by nobody and ``||xy(X) - c_L|| <= r_L``
  (an object outside every area is on no location);
* ``(agent-carry X)`` for the object the robot holds, ``(agent-free)`` when it holds none;
* ``(human-carry X)`` for every object the human holds;
* ``(agent-avoid-human)``, the robot's standing symbol, true in every deduced state unless disabled.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence

import numpy as np

from lgpjax.geometry.scene import Scene
from lgpjax.symbolic.errors import SymbolicError
from lgpjax.symbolic.problem import Fact


def deduce_facts(
    scene: Scene,
    robot_xy: Sequence[float],
    object_xyz: Mapping[str, Sequence[float]],
    robot_carry: str | None = None,
    human_carry: Collection[str] = (),
    *,
    avoid_human: bool = True,
    known_objects: Collection[str] | None = None,
) -> set[Fact]:
    """The symbolic state of one snapshot.

    Args:
      scene: the scene whose locations' area circles decide ``agent-at`` and ``on``.
      robot_xy: robot centre (x, y) in metres (extra coordinates ignored).
      object_xyz: object name -> position (x, y[, z]); only x, y are used.
      robot_carry: the object the robot holds, or None.
      human_carry: the objects the human holds.
      avoid_human: include ``(agent-avoid-human)``.
      known_objects: if given (e.g. ``problem.objects`` or the domain's constants), every object
        name used must be one of them.

    Returns:
      The set of facts, e.g. ``{("agent-at", "table"), ("on", "cup_red", "big_shelf"), ("agent-free",)}``.

    Raises:
      SymbolicError: an object name not in ``known_objects``, a carried object that is not in
        ``object_xyz``, an object carried by both agents, or a position that is not a finite 2- or
        3-vector.
    """
    names = {str(n).lower(): n for n in object_xyz}
    carried_by_human = {str(n).lower() for n in human_carry}
    carried_by_robot = None if robot_carry is None else str(robot_carry).lower()
    if known_objects is not None:
        known = {str(o).lower() for o in known_objects}
        used = set(names) | carried_by_human | ({carried_by_robot} if carried_by_robot else set())
        unknown = sorted(used - known)
        if unknown:
            raise SymbolicError(
                f"deduce_facts: unknown object(s) {', '.join(map(repr, unknown))}; known: {', '.join(sorted(known))}"
            )
    for name in sorted(carried_by_human | ({carried_by_robot} if carried_by_robot else set())):
        if name not in names:
            raise SymbolicError(
                f"deduce_facts: carried object {name!r} is not among the snapshot's objects "
                f"({', '.join(sorted(names)) or 'none'})"
            )
    if carried_by_robot is not None and carried_by_robot in carried_by_human:
        raise SymbolicError(f"deduce_facts: object {carried_by_robot!r} is carried by both the robot and the human")
    facts: set[Fact] = set()
    robot = _xy(robot_xy, "robot_xy")
    here = scene.location_at(robot)
    if here is not None:
        facts.add(("agent-at", here))
    for name, raw in names.items():
        xy = _xy(object_xyz[raw], f"object_xyz[{raw!r}]")
        if name == carried_by_robot or name in carried_by_human:
            continue
        loc = scene.location_at(xy)
        if loc is not None:
            facts.add(("on", name, loc))
    if carried_by_robot is None:
        facts.add(("agent-free",))
    else:
        facts.add(("agent-carry", carried_by_robot))
    facts.update(("human-carry", name) for name in carried_by_human)
    if avoid_human:
        facts.add(("agent-avoid-human",))
    return facts


def _xy(value: Sequence[float], what: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float).ravel()
    if arr.shape[0] not in (2, 3) or not np.all(np.isfinite(arr)):
        raise SymbolicError(f"deduce_facts: {what} must be a finite (x, y) or (x, y, z), got {value!r}")
    return arr[:2]
