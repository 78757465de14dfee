"""Procedural full-body motion of a person setting and clearing a table, at 120 Hz.

``synthesize_recording(plan)`` turns a :class:`~lgpjax.data.records.RecordingPlan`
into :class:`~lgpjax.data.records.RecordingArrays`. The person:

1. stands briefly at ``plan.start_xy``;
2. for every carry: walks to a *stance* in front of the source location, reaches
   (a pause of 0.5-1 s) and grasps the object with the right hand, walks to a
   stance at the target location, reaches and releases it at ``target_xyz``;
   between task stretches the person stands for 0.8-1.8 s.

Walking paths avoid the furniture and chair discs inflated by the human radius
(:mod:`lgpjax.data.synth.paths2d`); a stance may lie inside its own location's disc
(people stand next to a table, inside the robot's obstacle circle) but outside
the furniture footprint inflated by the human radius. Speed along a path:
``v(t) = v_max (1 - cos(pi t / T_a)) / 2`` up and down ramps of ``T_a`` seconds
around a cruise at ``v_max ~ U(1.1, 1.45)`` m/s (MoGaze's participants walk briskly:
about 1,600 pick-and-place actions in 180 minutes, 6.6 s each). Heading = path tangent
(Gaussian-smoothed), turning in place with a smoothstep at stances.

Joint angles: a gait driven by the phase ``phi = 2 pi int v / stride`` (hip
flexion, knee bump in swing, ankle, counter arm swing, pelvis / torso twist,
vertical bob), amplitudes scaled by ``v / 1.2``; the right arm holds a carry
posture while carrying; at each grasp / release the torso and right arm blend
(smoothstep weight ``w``) into an inverse-kinematics solution that puts the
right hand point exactly on the object (batched damped Gauss-Newton on the
numpy FK), with knees bent analytically (feet kept on the floor) for low
shelves. Carried objects follow the hand point (FK), rest at their target after
the release; the goggles follow the eye point of the head frame; the gaze point
is the next object to pick or the target of the carried one.

Everything per frame is vectorised numpy; only the list of carries is looped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lgpjax.data import format as fmt
from lgpjax.data.errors import DataError
from lgpjax.data.human_model import (
    EYE_POINT, RIGHT_HAND_POINT, column, forward_kinematics_numpy, offset_vector,
    point_in_frame, rotation_to_quat_xyzw, standing_base_height, yaw_quat_xyzw,
)
from lgpjax.data.synth.paths2d import DiscWorld, path_length, resample_by_arclength, round_corners, walking_path
from lgpjax.data.records import RecordingArrays, RecordingPlan
from lgpjax.geometry.scene import BODY_TO_LOCATION, CHAIR_RADIUS, HUMAN_RADIUS, LOCATION_SPECS

FPS = fmt.FRAME_RATE_HZ


@dataclass(frozen=True)
class MotionConfig:
    """Constants of the motion synthesiser.

    Attributes:
      speed_range: cruise walking speed ``v_max`` range (m/s), drawn per walk.
      ramp_time: acceleration / deceleration ramp ``T_a`` (s).
      pause_range: duration of one reach (pick or place) pause (s).
      grasp_hold: half-width of the plateau around the grasp / release frame (s).
      turn_time: duration of a turn in place at a stance (only between two reaches without a walk) (s).
      turn_window: the part of a walk at either end over which the heading blends from / to the stance yaw (s).
      start_idle: standing time at the start (s).
      task_idle: standing time between task stretches (s).
      end_idle: standing time after the last place (s).
      stride_per_height: stride length (two steps) per metre of body height.
      reach_distance: preferred horizontal pelvis-to-object distance at the table (m).
      standoff: gap between the human disc and a furniture footprint at a stance (m).
      heading_sigma: Gaussian smoothing of the walking heading (s).
    """

    speed_range: tuple[float, float] = (1.1, 1.45)
    ramp_time: float = 0.8
    pause_range: tuple[float, float] = (0.5, 1.0)
    grasp_hold: float = 0.12
    turn_time: float = 0.45
    turn_window: float = 1.5
    start_idle: tuple[float, float] = (0.5, 1.5)
    task_idle: tuple[float, float] = (0.8, 1.8)
    end_idle: tuple[float, float] = (1.0, 1.5)
    stride_per_height: float = 0.8
    reach_distance: float = 0.42
    standoff: float = 0.08
    heading_sigma: float = 0.2


DEFAULT_CONFIG = MotionConfig()

# IK variables: torso bend / side bend / twist, right shoulder X Y Z, right elbow flexion.
IK_COLUMNS: tuple[str, ...] = (
    "torsoRotX", "torsoRotY", "torsoRotZ", "rShoulderRotX", "rShoulderRotY", "rShoulderRotZ", "rElbowRotZ",
)
IK_LOWER = np.array([-0.15, -0.3, -0.9, -math.pi, -math.pi, -math.pi, 0.0])
IK_UPPER = np.array([1.4, 0.3, 0.9, math.pi, math.pi, math.pi, 2.6])
IK_WEIGHT = np.array([4.0, 6.0, 3.0, 1.0, 1.0, 1.0, 1.0])  # cost of moving each variable
IK_START = np.array([0.3, 0.0, 0.0, -1.0, -1.4, 0.0, 0.5])
# Right arm postures: hanging (walking, with swing added) and carrying (hand in front).
ARM_HANG = {"ShoulderRotY": 1.45, "ElbowRotZ": 0.3}
CARRY_POSE = {"rShoulderRotX": -0.2, "rShoulderRotY": -1.4, "rShoulderRotZ": 0.0, "rElbowRotZ": 1.55}


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * x * (10 - 15 * x + 6 * x * x)


def _wrap(a: np.ndarray | float) -> np.ndarray | float:
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def _gaussian_smooth(x: np.ndarray, sigma_frames: float) -> np.ndarray:
    """Gaussian smoothing with edge values held (``mode='nearest'``)."""
    if sigma_frames <= 0 or len(x) < 3:
        return x
    half = int(3 * sigma_frames)
    k = np.exp(-0.5 * (np.arange(-half, half + 1) / sigma_frames) ** 2)
    k /= k.sum()
    padded = np.concatenate([np.full(half, x[0]), x, np.full(half, x[-1])])
    return np.convolve(padded, k, mode="valid")


# ----------------------------------------------------------------------------- room


class _Room:
    """Furniture of one recording: location centres, yaw, footprints, the disc world for walking."""

    def __init__(self, plan: RecordingPlan):
        self.centers: dict[str, np.ndarray] = {}
        self.yaw: dict[str, float] = {}
        chairs = []
        for body, (x, y, yaw) in plan.furniture.items():
            if body in BODY_TO_LOCATION:
                loc = BODY_TO_LOCATION[body]
                self.centers[loc] = np.array([x, y], float)
                self.yaw[loc] = float(yaw)
            elif body in fmt.CHAIR_BODIES:
                chairs.append((x, y))
            else:
                raise DataError(f"recording {plan.name}: unknown furniture body {body!r} in the plan")
        missing = [n for n in LOCATION_SPECS if n not in self.centers]
        if missing:
            raise DataError(f"recording {plan.name}: the plan lacks furniture for {', '.join(missing)}")
        self.locations = tuple(LOCATION_SPECS)
        discs = [(*self.centers[n], LOCATION_SPECS[n].obstacle_radius + HUMAN_RADIUS) for n in self.locations]
        discs += [(x, y, CHAIR_RADIUS + HUMAN_RADIUS) for x, y in chairs]
        self.discs = np.asarray(discs, float)
        self.disc_index = {n: i for i, n in enumerate(self.locations)}
        self.worlds = (DiscWorld(self.discs, margin=0.15), DiscWorld(self.discs, margin=0.03))

    def frame(self, loc: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(centre, front normal = local x, lateral = local y) of a location."""
        a = self.yaw[loc]
        return self.centers[loc], np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)])

    def footprint_exit(self, loc: str, u: np.ndarray) -> float:
        """Distance from the centre along unit ``u`` to the footprint rectangle's boundary."""
        _, n, t = self.frame(loc)
        w, d = LOCATION_SPECS[loc].footprint
        ux, uy = abs(float(u @ n)), abs(float(u @ t))
        return min(w / 2 / ux if ux > 1e-9 else np.inf, d / 2 / uy if uy > 1e-9 else np.inf)

    def exit_radius(self, loc: str) -> float:
        """Circumradius of the footprint + human radius + 3 cm: beyond it the footprint is cleared in every direction."""
        w, d = LOCATION_SPECS[loc].footprint
        return math.hypot(w / 2, d / 2) + HUMAN_RADIUS + 0.03

    def path_clears_footprints(self, path: np.ndarray) -> bool:
        """Every vertex of ``path`` (dense) keeps the human radius off every footprint."""
        return all(self.outside_footprint(p, loc, HUMAN_RADIUS) for loc in self.locations for p in path)

    def clearance_ok(self, p: np.ndarray, own: str) -> bool:
        """``p`` outside every disc but its own location's, and outside the own footprint + human radius."""
        d = np.linalg.norm(self.discs[:, :2] - p, axis=1)
        ok = d >= self.discs[:, 2] - 1e-9
        ok[self.disc_index[own]] = True
        return bool(ok.all()) and self.outside_footprint(p, own, HUMAN_RADIUS)

    def _segment_ok(self, p: np.ndarray, e: np.ndarray, own: str) -> bool:
        """The radial leg ``p -> e`` clears every disc but the own location's."""
        from lgpjax.data.synth.paths2d import segment_disc_distance

        d = segment_disc_distance(p, e, self.discs[:, :2])
        ok = d >= self.discs[:, 2] - 1e-9
        ok[self.disc_index[own]] = True
        return bool(ok.all())

    def outside_footprint(self, p: np.ndarray, loc: str, radius: float) -> bool:
        c, n, t = self.frame(loc)
        w, d = LOCATION_SPECS[loc].footprint
        v = p - c
        lx, ly = float(v @ n), float(v @ t)
        dx, dy = max(abs(lx) - w / 2, 0.0), max(abs(ly) - d / 2, 0.0)
        return math.hypot(dx, dy) >= radius - 1e-9

    def stance(self, loc: str, obj_xy: np.ndarray, from_xy: np.ndarray, cfg: MotionConfig) -> np.ndarray:
        """Where the pelvis stands to reach ``obj_xy`` on ``loc``.

        Shelves: in front of the shelf (along its front normal) at the object's
        lateral offset, ``footprint_x / 2 + human radius + standoff`` from the
        centre line. Table: on the ray from the centre through the object (or
        towards ``from_xy`` when the object is near the centre) at
        ``clip(|o - c| + reach_distance, footprint exit + r_h + standoff, r_disc)``;
        the ray turns in 5 degree steps until the stance clears chairs and other furniture.
        """
        c, n, t = self.frame(loc)
        spec = LOCATION_SPECS[loc]
        r_disc = spec.obstacle_radius + HUMAN_RADIUS
        if loc != "table":
            lateral = float(np.clip((obj_xy - c) @ t, -spec.footprint[1] / 2, spec.footprint[1] / 2))
            base = spec.footprint[0] / 2 + HUMAN_RADIUS + cfg.standoff
            for extra in np.arange(0.0, r_disc, 0.05):
                p = c + (base + extra) * n + lateral * t
                d = float(np.linalg.norm(p - c))
                e = c + (p - c) * max(1.0, self.exit_radius(loc) / d)
                if self.clearance_ok(p, loc) and self.clearance_ok(e, loc) and self._segment_ok(p, e, loc):
                    return p
            raise DataError(f"no free stance in front of {loc} at {c.round(3).tolist()}")
        v = obj_xy - c
        dist = float(np.linalg.norm(v))
        u0 = v / dist if dist > 0.15 else (from_xy - c) / max(float(np.linalg.norm(from_xy - c)), 1e-9)
        base_angle = math.atan2(u0[1], u0[0])
        for k in range(72):
            da = math.radians(5.0) * ((k + 1) // 2) * (1 if k % 2 else -1)
            u = np.array([math.cos(base_angle + da), math.sin(base_angle + da)])
            along = max(float(v @ u), 0.0)
            r_min = self.footprint_exit(loc, u) + HUMAN_RADIUS + cfg.standoff
            r = float(np.clip(along + cfg.reach_distance, r_min, max(r_disc, r_min)))
            p = c + r * u
            e = c + max(r, self.exit_radius(loc)) * u
            if self.clearance_ok(p, loc) and self.clearance_ok(e, loc) and self._segment_ok(p, e, loc):
                return p
        raise DataError(f"no free stance at the table at {c.round(3).tolist()}")


# ----------------------------------------------------------------------------- timeline


@dataclass
class _Piece:
    """A stretch of frames: ``kind`` in walk / reach / idle."""

    kind: str
    xy: np.ndarray  # [n, 2]
    speed: np.ndarray  # [n]
    yaw: np.ndarray | None = None  # [n] raw walking heading (walks)
    face_yaw: float | None = None  # reach: yaw facing the object
    target: np.ndarray | None = None  # reach: hand target xyz
    grasp: int = 0  # reach: grasp frame inside the piece
    hold: int = 0  # reach: plateau half-width (frames)
    squat: float = 0.0  # reach: base lowering (m)
    event: str = ""  # reach: "pick" / "place"

    @property
    def n(self) -> int:
        return len(self.speed)


def _walk(room: _Room, a: np.ndarray, a_loc: str | None, b: np.ndarray, b_loc: str | None,
          rng: np.random.Generator, cfg: MotionConfig) -> _Piece | None:
    """Walk from ``a`` to ``b`` with the ramped speed profile.

    Path: radially out of the start location to its exit circle
    (footprint circumradius + human radius), a smoothed visibility-graph path
    between the exits, radially in to ``b``; the joins are rounded as far as
    the discs (relaxed to the stance distances) and footprints allow.
    """
    def exit_point(p: np.ndarray, loc: str | None) -> np.ndarray:
        if loc is None:
            return p
        c = room.centers[loc]
        d = float(np.linalg.norm(p - c))
        r_exit = room.exit_radius(loc)
        return p if d >= r_exit or d < 1e-9 else c + (p - c) * (r_exit / d)

    def relax(p: np.ndarray) -> dict[int, float]:
        out = {}
        for i, (x, y, r) in enumerate(room.discs):
            d = math.hypot(p[0] - x, p[1] - y)
            if d < r:  # inside a disc (own location or a start point): leave it outwards
                out[i] = d - 0.01
        return out

    ea, eb = exit_point(a, a_loc), exit_point(b, b_loc)
    middle = walking_path(room.worlds, ea, eb, relax(ea), relax(eb))
    raw = np.concatenate([a[None], middle, b[None]])
    keep = np.concatenate([[True], np.linalg.norm(np.diff(raw, axis=0), axis=1) > 1e-9])
    raw = raw[keep]
    ends_relax = {}
    for p in (a, b):
        for k, v in relax(p).items():
            ends_relax[k] = min(ends_relax.get(k, v), v)
    path = raw
    for cut in (0.3, 0.15, 0.08, 0.04):
        cand = round_corners(raw, cut)
        if room.worlds[-1].polyline_free(cand, ends_relax, {}) and room.path_clears_footprints(cand):
            path = cand
            break
    length = path_length(path)
    if length < 0.02:
        return None
    v_max = float(rng.uniform(*cfg.speed_range))
    t_a = cfg.ramp_time
    if length < v_max * t_a:
        v_max = length / t_a
    total = 2 * t_a + (length - v_max * t_a) / v_max
    n = max(int(math.ceil(total * FPS)), 2)
    t = np.arange(n) * (total / n)  # n frames spanning [0, total)
    up = t < t_a
    td = total - t
    down = td < t_a
    s = np.where(up, v_max / 2 * (t - t_a / math.pi * np.sin(math.pi * t / t_a)), v_max * t_a / 2 + v_max * (t - t_a))
    s = np.where(down, length - v_max / 2 * (td - t_a / math.pi * np.sin(math.pi * td / t_a)), s)
    xy, tangent = resample_by_arclength(path, s)
    speed = np.where(up, v_max * (1 - np.cos(math.pi * t / t_a)) / 2, v_max)
    speed = np.where(down, v_max * (1 - np.cos(math.pi * td / t_a)) / 2, speed) * (total / n * FPS)
    yaw = np.unwrap(np.arctan2(tangent[:, 1], tangent[:, 0]) + math.pi / 2)
    yaw = _gaussian_smooth(yaw, cfg.heading_sigma * FPS)
    return _Piece("walk", xy, speed, yaw=yaw)


def _reach(stance: np.ndarray, target: np.ndarray, event: str, body_offsets: dict[str, float],
           rng: np.random.Generator, cfg: MotionConfig) -> _Piece:
    n = int(round(rng.uniform(*cfg.pause_range) * FPS))
    d = target[:2] - stance
    face = math.atan2(d[1], d[0]) + math.pi / 2
    horizontal = float(np.linalg.norm(d))
    shoulder = abs(offset_vector(body_offsets, "rShoulder")[0] + offset_vector(body_offsets, "rinnerShoulder")[0])
    face += 0.7 * math.atan2(shoulder, max(horizontal, 0.1))  # turn left: right shoulder towards the object
    squat = float(np.clip((0.62 - target[2]) * 0.8, 0.0, 0.3))
    return _Piece("reach", np.repeat(stance[None], n, 0), np.zeros(n), face_yaw=face, target=target,
                  grasp=n // 2, hold=int(round(cfg.grasp_hold * FPS)), squat=squat, event=event)


def _idle(xy: np.ndarray, seconds: float) -> _Piece:
    n = max(int(round(seconds * FPS)), 1)
    return _Piece("idle", np.repeat(xy[None], n, 0), np.zeros(n))


# ----------------------------------------------------------------------------- kinematics


def _leg_bend(drop: np.ndarray, thigh: float, shank: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hip, knee, ankle X angles that lower the hip by ``drop`` with the ankle straight below it.

    Hip-ankle distance ``D = L1 + L2 - drop``; knee ``beta = acos((D^2 - L1^2 - L2^2) / (2 L1 L2))``;
    thigh tilt ``alpha = atan2(L2 sin beta, L1 + L2 cos beta)``; angles ``(-alpha, beta, alpha - beta)``
    (the foot keeps its orientation).
    """
    dist = thigh + shank - np.clip(drop, 0.0, 0.5 * (thigh + shank))
    cos_b = np.clip((dist**2 - thigh**2 - shank**2) / (2 * thigh * shank), -1.0, 1.0)
    beta = np.arccos(cos_b)
    alpha = np.arctan2(shank * np.sin(beta), thigh + shank * np.cos(beta))
    return -alpha, beta, alpha - beta


def _solve_reach_ik(rows: np.ndarray, targets: np.ndarray, offsets: dict[str, float],
                    iterations: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """Batched IK of the right hand point onto ``targets [E, 3]`` over :data:`IK_COLUMNS`.

    Weighted minimum-norm damped Gauss-Newton from :data:`IK_START`:
    ``dq = W^-1 J^T (J W^-1 J^T + lambda I)^-1 e``, ``J`` by central differences of
    the numpy FK, steps clipped to 0.3 rad and to the joint bounds; ``lambda``
    falls from 1e-2 to 1e-10. Returns the solutions ``[E, 7]`` and the residual
    distances ``[E]`` (m).
    """
    cols = [column(c) for c in IK_COLUMNS]
    e_count = len(targets)
    q = np.repeat(IK_START[None], e_count, 0)
    w_inv = 1.0 / IK_WEIGHT
    eps = 1e-6
    nv = len(cols)

    def hand(qv: np.ndarray) -> np.ndarray:  # qv [..., E, 7] -> [..., E, 3]
        r = np.broadcast_to(rows, qv.shape[:-1] + (rows.shape[-1],)).copy()
        r[..., cols] = qv
        t = forward_kinematics_numpy(r, offsets, ("rWrist",))["rWrist"]
        return point_in_frame(t, RIGHT_HAND_POINT)

    for it in range(iterations):
        lam = 10.0 ** (-2 - 8 * it / max(iterations - 1, 1))
        pert = np.concatenate([q[None] + eps * np.eye(nv)[:, None, :], q[None] - eps * np.eye(nv)[:, None, :], q[None]])
        p = hand(pert)  # [2 nv + 1, E, 3]
        jac = ((p[:nv] - p[nv:2 * nv]) / (2 * eps)).transpose(1, 2, 0)  # [E, 3, nv]
        err = targets - p[-1]
        jw = jac * w_inv
        a = jw @ jac.transpose(0, 2, 1) + lam * np.eye(3)
        dq = (jw.transpose(0, 2, 1) @ np.linalg.solve(a, err[..., None]))[..., 0]
        norm = np.linalg.norm(dq, axis=1, keepdims=True)
        dq = dq * np.minimum(1.0, 0.3 / np.maximum(norm, 1e-12))
        q = np.clip(q + dq, IK_LOWER, IK_UPPER)
    residual = np.linalg.norm(targets - hand(q), axis=1)
    return q, residual


def _gait_angles(human: np.ndarray, phase: np.ndarray, amp: np.ndarray) -> None:
    """Write the walking gait into ``human [T, 66]`` (angles scale with ``amp``; zero when standing)."""
    s, c = np.sin(phase), np.cos(phase)
    sr = np.sin(phase + math.pi)
    for side, sp, ph in (("l", s, phase), ("r", sr, phase + math.pi)):
        human[:, column(f"{side}HipRotX")] = -amp * (0.38 * sp + 0.05)
        swing = (0.5 * (1 + np.cos(ph - (-0.5)))) ** 3
        human[:, column(f"{side}KneeRotX")] = amp * (0.1 + 0.6 * swing)
        human[:, column(f"{side}AnkleRotX")] = amp * (0.15 * np.sin(ph + 1.0) - 0.05)
    human[:, column("lShoulderRotX")] = amp * 0.3 * s
    human[:, column("lShoulderRotY")] = ARM_HANG["ShoulderRotY"]
    human[:, column("lElbowRotZ")] = -ARM_HANG["ElbowRotZ"] - amp * 0.1 * (1 + s)
    human[:, column("rShoulderRotX")] = -amp * 0.3 * s
    human[:, column("rShoulderRotY")] = -ARM_HANG["ShoulderRotY"]
    human[:, column("rElbowRotZ")] = ARM_HANG["ElbowRotZ"] + amp * 0.1 * (1 - s)
    human[:, column("pelvisRotZ")] = amp * 0.08 * s
    human[:, column("torsoRotZ")] = -amp * 0.06 * s
    human[:, column("torsoRotX")] = amp * 0.05
    human[:, column("neckRotX")] = 0.05 * amp
    del c


def _assemble_yaw(pieces: list[_Piece], starts: np.ndarray, cfg: MotionConfig) -> np.ndarray:
    """Continuous base yaw over all pieces.

    A walk follows its path heading but starts from the previous piece's yaw and
    ends at the next reach's facing yaw, blended with smoothsteps over
    ``min(turn_window, 0.45 n)`` at each end (the turn happens while speed is
    low). Reaches hold their facing yaw (turning in place only when two reaches
    follow without a walk); idles hold the previous yaw.
    """
    total = int(starts[-1])
    yaw = np.empty(total)
    first_walk = next((p for p in pieces if p.kind == "walk"), None)
    prev = float(first_walk.yaw[0]) if first_walk is not None else float(pieces[0].face_yaw or 0.0)
    for k, p in enumerate(pieces):
        sl = slice(starts[k], starts[k + 1])
        n = p.n
        i = np.arange(n)
        if p.kind == "walk":
            y = p.yaw + 2 * np.pi * np.round((prev - p.yaw[0]) / (2 * np.pi))
            nxt = pieces[k + 1] if k + 1 < len(pieces) else None
            end_face = float(y[-1])
            if nxt is not None and nxt.kind == "reach":
                end_face = float(y[-1]) + float(_wrap(nxt.face_yaw - y[-1]))
            tau = max(min(int(cfg.turn_window * FPS), int(0.45 * n)), 1)
            y = y + (prev - y[0]) * (1 - _smoothstep(i / tau))
            y = y + (end_face - y[-1]) * _smoothstep((i - (n - 1 - tau)) / tau)
        elif p.kind == "reach":
            face = prev + float(_wrap(p.face_yaw - prev))
            tau = max(min(int(cfg.turn_time * FPS), n // 3), 1)
            y = face + (prev - face) * (1 - _smoothstep(i / tau))
        else:
            y = np.full(n, prev)
        yaw[sl] = y
        prev = float(y[-1])
    return yaw


# ----------------------------------------------------------------------------- main


def _check_plan(plan: RecordingPlan) -> None:
    missing = [o for o in fmt.MOVABLE_OBJECTS if o not in plan.initial_objects]
    unknown = [o for o in plan.initial_objects if o not in fmt.MOVABLE_OBJECTS]
    if missing or unknown:
        raise DataError(
            f"recording {plan.name}: initial_objects lacks {missing} / has unknown {unknown}"
        )
    for task in plan.tasks:
        for carry in task.carries:
            if carry.obj not in fmt.MOVABLE_OBJECTS:
                raise DataError(f"recording {plan.name}: task {task.task} carries unknown object {carry.obj!r}")
            for loc in (carry.source, carry.target):
                if loc not in LOCATION_SPECS:
                    raise DataError(f"recording {plan.name}: carry of {carry.obj} names unknown location {loc!r}")
    if not np.all(np.isfinite(np.asarray(plan.start_xy, float))):
        raise DataError(f"recording {plan.name}: start_xy {plan.start_xy} is not finite")


def synthesize_recording(plan: RecordingPlan, config: MotionConfig = DEFAULT_CONFIG) -> RecordingArrays:
    """120 Hz human joints, object and goggles poses, segments, gaze and task ranges of ``plan``.

    Deterministic given ``plan.seed``. See the module docstring for the model.
    """
    return synthesize_recording_with_stats(plan, config)[0]


def synthesize_recording_with_stats(
    plan: RecordingPlan, config: MotionConfig = DEFAULT_CONFIG
) -> tuple[RecordingArrays, dict[str, float]]:
    """:func:`synthesize_recording` plus diagnostics: ``ik_residual_max`` (m), ``n_reaches``, ``n_frames``."""
    _check_plan(plan)
    cfg = config
    rng = np.random.default_rng(plan.seed)
    room = _Room(plan)
    offsets = plan.body.offsets
    rest = {o: np.asarray(p, float) for o, p in plan.initial_objects.items()}

    # ---- timeline of pieces (loop over carries only)
    pieces: list[_Piece] = []
    carries_info = []  # (obj, pick piece index, place piece index)
    task_marks = []  # (task, first piece index, last piece index)
    here = np.asarray(plan.start_xy, float)
    here_loc: str | None = None
    pieces.append(_idle(here, rng.uniform(*cfg.start_idle)))
    for ti, task in enumerate(plan.tasks):
        first = len(pieces)
        if ti > 0:
            pieces.append(_idle(here, rng.uniform(*cfg.task_idle)))
        for carry in task.carries:
            obj_at = rest[carry.obj]
            target = np.asarray(carry.target_xyz, float)
            idx = []
            for loc, goal_xyz, event in ((carry.source, obj_at, "pick"), (carry.target, target, "place")):
                stance = room.stance(loc, goal_xyz[:2], here, cfg)
                walk = _walk(room, here, here_loc, stance, loc, rng, cfg)
                if walk is not None:
                    pieces.append(walk)
                idx.append(len(pieces))
                pieces.append(_reach(stance, goal_xyz, event, offsets, rng, cfg))
                here, here_loc = stance, loc
            rest[carry.obj] = target
            carries_info.append((carry.obj, idx[0], idx[1], obj_at, target))
        task_marks.append((task.task, first, len(pieces) - 1))
    pieces.append(_idle(here, rng.uniform(*cfg.end_idle)))

    starts = np.cumsum([0] + [p.n for p in pieces])
    total = int(starts[-1])

    # ---- base trajectory: xy, speed, continuous yaw
    xy = np.concatenate([p.xy for p in pieces])
    speed = np.concatenate([p.speed for p in pieces])
    yaw = _assemble_yaw(pieces, starts, cfg)

    # ---- reach weights and events
    weight = np.zeros(total)
    squat = np.zeros(total)
    look = np.zeros(total)
    reach_pieces = [k for k, p in enumerate(pieces) if p.kind == "reach"]
    grasp_frames = {}
    for k in reach_pieces:
        p = pieces[k]
        i = np.arange(p.n)
        g0, g1 = p.grasp - p.hold, p.grasp + p.hold
        w = np.where(i < g0, _smoothstep(i / max(g0, 1)), 1.0)
        w = np.where(i > g1, _smoothstep((p.n - 1 - i) / max(p.n - 1 - g1, 1)), w)
        sl = slice(starts[k], starts[k + 1])
        weight[sl] = w
        squat[sl] = w * p.squat
        look[sl] = w
        grasp_frames[k] = int(starts[k] + p.grasp)

    # ---- joint rows
    human = np.zeros((total, len(fmt.HUMAN_COLUMNS)))
    h0 = standing_base_height(offsets)
    stride = cfg.stride_per_height * plan.body.height
    phase = 2 * np.pi * np.cumsum(speed / stride) / FPS + rng.uniform(0, 2 * np.pi)
    amp = np.clip(speed / 1.2, 0.0, 1.15)
    _gait_angles(human, phase, amp)
    thigh = -offset_vector(offsets, "rKnee")[2]
    shank = -offset_vector(offsets, "rAnkle")[2]
    hip, knee, ankle = _leg_bend(squat, thigh, shank)
    reaching = squat > 0
    for side in "lr":
        for name, val in (("HipRotX", hip), ("KneeRotX", knee), ("AnkleRotX", ankle)):
            col = column(f"{side}{name}")
            human[reaching, col] = val[reaching]
    human[:, 0:2] = xy
    human[:, 2] = h0 - amp * (0.015 + 0.012 * np.cos(2 * phase)) - squat
    human[:, 5] = yaw
    human[:, column("neckRotX")] += 0.3 * look
    human[:, column("headRotX")] = 0.15 * look

    carrying = np.zeros(total, dtype=bool)
    labels = []
    for obj, kp, kq, _, _ in carries_info:
        carrying[grasp_frames[kp]:grasp_frames[kq]] = True
        labels.append((obj, grasp_frames[kp], grasp_frames[kq]))
    for name, val in CARRY_POSE.items():
        col = column(name)
        human[carrying, col] = val

    # IK at every grasp / release frame, then blend the torso and right arm by the reach weight.
    if reach_pieces:
        gframes = np.array([grasp_frames[k] for k in reach_pieces])
        targets = np.stack([pieces[k].target for k in reach_pieces])
        q_ik, residual = _solve_reach_ik(human[gframes], targets, offsets)
        ik_cols = [column(c) for c in IK_COLUMNS]
        for e, k in enumerate(reach_pieces):
            sl = slice(starts[k], starts[k + 1])
            w = weight[sl][:, None]
            human[sl, ik_cols] = (1 - w) * human[sl, ik_cols] + w * q_ik[e]
    else:
        residual = np.zeros(0)

    # ---- forward kinematics: hand point (carried objects) and eye point (goggles)
    fk = forward_kinematics_numpy(human, offsets, ("head", "rWrist"))
    hand = point_in_frame(fk["rWrist"], RIGHT_HAND_POINT)
    eye = point_in_frame(fk["head"], EYE_POINT)
    head_quat = rotation_to_quat_xyzw(fk["head"][:, :3, :3])

    objects: dict[str, np.ndarray] = {}
    for body, (x, y, a) in plan.furniture.items():
        row = np.concatenate([[x, y, 0.0], yaw_quat_xyzw(np.array(a))])
        objects[body] = np.repeat(row[None], total, 0)
    initial = {o: np.asarray(p, float) for o, p in plan.initial_objects.items()}
    for obj in fmt.MOVABLE_OBJECTS:
        arr = np.zeros((total, 7))
        arr[:, 6] = 1.0
        arr[:, :3] = initial[obj]
        objects[obj] = arr
    for (obj, g_pick, g_place), (_, _, _, _, target) in zip(labels, carries_info):
        arr = objects[obj]
        arr[g_pick:g_place, :3] = hand[g_pick:g_place]
        arr[g_place:, :3] = target
    objects[fmt.GOGGLES] = np.concatenate([eye, head_quat], axis=1)

    # ---- segments
    segments = []
    cursor = 0
    for obj, g_pick, g_place in labels:
        segments.append((cursor, g_pick, fmt.NULL_LABEL))
        segments.append((g_pick, g_place, obj))
        cursor = g_place
    segments.append((cursor, total, fmt.NULL_LABEL))
    segments = [s for s in segments if s[1] > s[0]]

    # ---- gaze: the next object to pick, or the carried object's target
    gaze = None
    if plan.name not in fmt.RECORDINGS_WITHOUT_GAZE:
        point = np.zeros((total, 3))
        cursor = 0
        last = np.asarray(room.centers["table"].tolist() + [0.73])
        for (obj, g_pick, g_place), (_, _, _, obj_at, target) in zip(labels, carries_info):
            point[cursor:g_pick] = obj_at
            point[g_pick:g_place] = target
            cursor = g_place
            last = target
        point[cursor:] = last
        gaze = np.zeros((total, fmt.GAZE_COLUMNS))
        gaze[:, 0] = np.arange(total) / FPS
        gaze[:, 1] = np.arange(total)
        gaze[:, fmt.GAZE_POINT] = point + rng.normal(0.0, 0.01, size=(total, 3))
        gaze[:, -1] = np.clip(0.9 + 0.05 * rng.standard_normal(total), 0.0, 1.0)

    # ---- task ranges: consecutive, covering [0, T)
    tasks = []
    for i, (task, first, last) in enumerate(task_marks):
        start = 0 if i == 0 else int(starts[first])
        end = total if i == len(task_marks) - 1 else int(starts[task_marks[i + 1][1]])
        tasks.append({"task": task, "start": start, "end": end})

    arrays = RecordingArrays(human=human, objects=objects, segments=segments, gaze=gaze, tasks=tasks)
    stats = {
        "ik_residual_max": float(residual.max()) if residual.size else 0.0,
        "n_reaches": int(residual.size),
        "n_frames": total,
    }
    return arrays, stats
