"""The high-level human policy: MaxEnt IRL over the symbolic task MDP, its rollouts and its evaluation.

Demonstrations are the stretches of one instruction (the one-person ``set_table_1`` by default)
as symbolic action sequences (:func:`predict.features.demo_actions`). Each demonstration lives in
its own task MDP (its objects, their start and goal locations, the human's start position) with
horizon ``H = max(4 k, n_actions) + slack`` for k objects (a demonstration may move an object
twice); the demo is padded to H states by staying where it ends. One reward ``r = F theta`` over the instance-independent features is learned from all of
them at once (:func:`predict.irl.maxent_irl_problems`; MDPs of one horizon are padded to a common
state count and vmapped).

A rollout samples ``a_t ~ pi_t(. | s_t)`` of the finite-horizon MaxEnt policy from the task's
start state; it *solves* the task when it reaches a goal state within H actions (the rollout ends
there) and *imitates* the demonstration exactly when its actions, without no-op stays, equal the
demonstration's. :func:`leave_one_participant_out` reports both shares over held-out participants.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lgpjax.data.records import Recording
from lgpjax.data.scene_from_data import scene_from_recording
from lgpjax.data.segments import TaskSegment, task_stretches
from predict.config import PolicyConfig
from predict.errors import PredictError
from predict.features import (
    ACTIONS,
    FEATURES,
    TaskInstance,
    TaskMDP,
    build_mdp,
    demo_actions,
    strip_stays,
    task_instance,
)
from predict.irl import IRLProblem, maxent_irl_problems, soft_value_iteration


@dataclass(frozen=True)
class Demonstration:
    """One demonstrated task: the instance, its participant and its symbolic actions."""

    instance: TaskInstance
    participant: str
    actions: tuple[str, ...]

    def horizon(self, slack: int) -> int:
        """``max(4 k, len(actions)) + slack``: room for the demonstration (which may move an object twice)."""
        return max(4 * len(self.instance.objects), len(self.actions)) + int(slack)


def participant_of(recording_name: str) -> str:
    """``p3_1 -> p3``."""
    return recording_name.split("_")[0]


def segment_demonstration(recording: Recording, segment: TaskSegment) -> Demonstration:
    """One task segment as a :class:`Demonstration` (its task, participant and symbolic actions)."""
    scene = scene_from_recording(recording, segment.start)
    return Demonstration(task_instance(recording, segment, scene), participant_of(recording.name),
                         tuple(demo_actions(recording, segment, scene)))


def recording_demonstrations(recording: Recording, task: str) -> list[Demonstration]:
    """Every stretch of instruction ``task`` in ``recording`` (with at least one carry) as a :class:`Demonstration`."""
    demos = []
    for segment in task_stretches(recording):
        if segment.task != task or not segment.carries:
            continue
        scene = scene_from_recording(recording, segment.start)
        instance = task_instance(recording, segment, scene)
        demos.append(Demonstration(instance, participant_of(recording.name),
                                   tuple(demo_actions(recording, segment, scene))))
    return demos


def demo_states(mdp: TaskMDP, actions: Sequence[str], horizon: int) -> np.ndarray:
    """``int [H]``: the states ``s_0 .. s_{H-1}`` of ``actions`` from the start state, padded by staying.

    The stay at the end is ``go`` to the location the demonstration ends at (a no-op).
    """
    s = mdp.state_index(mdp.instance.initial_state())
    states = [s]
    for action in actions:
        s = mdp.step(s, action)
        states.append(s)
    if not mdp.goal[states[-1]]:
        raise PredictError(f"demonstration {mdp.instance.recording}:{mdp.instance.start} does not reach its goal")
    if len(states) > horizon:
        raise PredictError(f"demonstration {mdp.instance.recording}:{mdp.instance.start} has {len(actions)} "
                           f"actions, more than the horizon {horizon} allows")
    return np.asarray((states + [states[-1]] * horizon)[:horizon], dtype=np.int64)


def _bucket(n: int) -> int:
    return 1 << (max(n, 1) - 1).bit_length()


def _problems(demos: Sequence[Demonstration], slack: int) -> list[IRLProblem]:
    """All demos as one :class:`IRLProblem`: one MDP per distinct task structure (object totals and goal
    counts; demos of one structure differ only in their start state), padded to a common state count,
    horizons to the longest.

    A demo of horizon ``H_n`` starts at step ``H - H_n`` of the common horizon ``H`` (exact, see
    :class:`IRLProblem`). Padded states have zero features and one valid self-loop; no demo starts
    there. State, MDP and demo counts are padded to powers of two (padding carries weight 0) so that
    the folds of a cross-validation share their compiled programs.
    """
    groups: dict[tuple, list[tuple]] = {}
    for demo in demos:
        mdp = build_mdp(demo.instance)
        H = demo.horizon(slack)
        key = (demo.instance.totals, demo.instance.goal_counts())
        groups.setdefault(key, []).append((mdp, demo_states(mdp, demo.actions, H), H))
    items = list(groups.values())
    H = max(h for group in items for _, _, h in group)
    S = _bucket(max(group[0][0].n_states for group in items))
    M = _bucket(len(items))
    N = _bucket(max(len(group) for group in items))
    A, K = len(ACTIONS), len(FEATURES)
    succ = np.tile(np.arange(S)[None, :, None], (M, 1, A))
    mask = np.zeros((M, S, A), bool)
    mask[:, :, 0] = True
    feats = np.zeros((M, S, K))
    demos_arr = np.zeros((M, N, H), np.int64)
    weights = np.zeros((M, N))
    start = np.zeros((M, N), np.int64)
    for m, group in enumerate(items):
        mdp = group[0][0]
        n = mdp.n_states
        succ[m, :n] = mdp.successor
        mask[m, :n] = mdp.action_mask
        feats[m, :n] = mdp.features
        for j, (_, states, h) in enumerate(group):
            demos_arr[m, j, :h] = states
            weights[m, j] = 1.0
            start[m, j] = H - h
    return [IRLProblem(succ, feats, demos_arr, H, mask, weights, start)]


@dataclass(frozen=True)
class TaskPolicy:
    """A learned reward over :data:`predict.features.FEATURES` and the MaxEnt policy it induces.

    Attributes:
      theta: reward weights ``[len(FEATURES)]``.
      horizon_slack: ``H = 4 k + horizon_slack``.
    """

    theta: np.ndarray
    horizon_slack: int = 2

    def policy(self, mdp: TaskMDP, horizon: int | None = None) -> np.ndarray:
        """``pi [H, S, A]`` of the finite-horizon MaxEnt policy in ``mdp``."""
        H = mdp.instance.horizon(self.horizon_slack) if horizon is None else int(horizon)
        n = mdp.n_states
        S = _bucket(n)  # states padded to a power of two, the horizon to a multiple of 8: few compilations
        H_run = 8 * -(-H // 8)
        succ = np.tile(np.arange(S)[:, None], (1, len(ACTIONS)))
        succ[:n] = mdp.successor
        mask = np.zeros((S, len(ACTIONS)), bool)
        mask[:, 0] = True
        mask[:n] = mdp.action_mask
        reward = np.zeros(S, np.float32)
        reward[:n] = mdp.features @ np.asarray(self.theta, np.float64)
        _, _, pi = soft_value_iteration(succ, reward, H_run, mask)
        # the policy with H steps left is the last H steps of the longer one
        return np.asarray(pi, dtype=np.float64)[H_run - H:, :n]

    def rollout(self, mdp: TaskMDP, rng: np.random.Generator, pi: np.ndarray | None = None,
                horizon: int | None = None, prefix: Sequence[str] = ()) -> PolicyRollout:
        """Sample actions until a goal state is reached or the horizon ends (``pi`` or the policy of ``horizon``);
        ``prefix``: actions taken first (each must apply; the policy goes on from the state they reach)."""
        pi = self.policy(mdp, horizon) if pi is None else pi
        s = mdp.state_index(mdp.instance.initial_state())
        s0, actions = s, []
        for t in range(pi.shape[0]):
            if mdp.goal[s]:
                break
            if t < len(prefix):
                actions.append(prefix[t])
                s = mdp.step(s, prefix[t])
                continue
            p = pi[t, s] / pi[t, s].sum()
            a = int(rng.choice(len(p), p=p))
            actions.append(ACTIONS[a])
            s = int(mdp.successor[s, a])
        return PolicyRollout(tuple(strip_stays(actions, mdp, s0)), bool(mdp.goal[s]), len(actions))

    def to_json(self) -> dict:
        return {"features": list(FEATURES), "theta": [float(x) for x in self.theta],
                "horizon_slack": int(self.horizon_slack)}

    @staticmethod
    def from_json(doc: object) -> TaskPolicy:
        """The policy of ``to_json``'s mapping; every field checked.

        Raises:
          PredictError: ``doc`` is not a mapping, its ``features`` differ from :data:`FEATURES`, its
            ``theta`` is not a list of ``len(FEATURES)`` finite numbers or its ``horizon_slack`` is not
            an integer >= 0 (the message names the field).
        """
        if not isinstance(doc, dict):
            raise PredictError(f"'policy' is a {type(doc).__name__}, expected a mapping")
        if doc.get("features") != list(FEATURES):
            raise PredictError(f"policy features {doc.get('features')} differ from this version's {list(FEATURES)}")
        theta = doc.get("theta")
        if (not isinstance(theta, list) or len(theta) != len(FEATURES)
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in theta)
                or not np.all(np.isfinite(np.asarray(theta, float)))):
            raise PredictError(f"'policy.theta' must be a list of {len(FEATURES)} finite numbers, got {theta!r:.200}")
        slack = doc.get("horizon_slack")
        if isinstance(slack, bool) or not isinstance(slack, int) or slack < 0:
            raise PredictError(f"'policy.horizon_slack' must be an integer >= 0, got {slack!r:.100}")
        return TaskPolicy(np.asarray(theta, float), slack)


def read_policy_file(path: str | Path) -> tuple[TaskPolicy, dict]:
    """``(policy, document)`` of a ``policy.json`` written by ``lgpjax predict train``.

    The document is a mapping whose ``policy`` entry is :meth:`TaskPolicy.to_json`'s mapping; the
    optional ``cross_validation`` and ``selected_segments`` entries are mappings or null. Every
    command that reads the file uses this reader, so a damaged file gives the same message everywhere.

    Raises:
      PredictError: ``<path>: unreadable policy file (...)``, naming what is wrong.
    """
    path = Path(path)

    def bad(why: str) -> PredictError:
        return PredictError(f"{path}: unreadable policy file ({why}); rerun `lgpjax predict train`")

    if not path.is_file():
        raise PredictError(f"{path}: no trained policy (run `lgpjax predict train`)")
    try:
        doc = json.loads(path.read_bytes().decode("utf-8"))
    except OSError as error:
        raise bad(error.strerror or str(error)) from None
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise bad(f"not JSON: {error}") from None
    if not isinstance(doc, dict):
        raise bad(f"the file holds a {type(doc).__name__}, expected a mapping")
    if "policy" not in doc:
        raise bad("no 'policy' entry")
    for key in ("cross_validation", "selected_segments"):
        if doc.get(key) is not None and not isinstance(doc[key], dict):
            raise bad(f"'{key}' is a {type(doc[key]).__name__}, expected a mapping or null")
    try:
        policy = TaskPolicy.from_json(doc["policy"])
    except PredictError as error:
        raise bad(str(error)) from None
    return policy, doc


@dataclass(frozen=True)
class PolicyRollout:
    """One sampled plan: actions without no-op stays, whether the goal was reached, steps used."""

    actions: tuple[str, ...]
    solved: bool
    steps: int


def fit_policy(demos: Sequence[Demonstration], config: PolicyConfig | None = None) -> TaskPolicy:
    """MaxEnt IRL over ``demos`` (see the module docstring); ``config`` defaults to ``PolicyConfig()``."""
    config = PolicyConfig() if config is None else config
    if not demos:
        raise PredictError(f"no demonstrations of {config.task!r} to learn the policy from")
    theta = maxent_irl_problems(_problems(demos, config.horizon_slack), steps=config.steps,
                                learning_rate=config.learning_rate, l2=config.l2)
    return TaskPolicy(theta, config.horizon_slack)


def evaluate_rollouts(policy: TaskPolicy, demos: Sequence[Demonstration], runs: int,
                      rng: np.random.Generator, horizon_slack: int | None = None) -> dict:
    """``runs`` rollouts per demo (horizon ``4 k + horizon_slack``, default the policy's): counts of solved runs
    and of exact imitations."""
    solved = exact = 0
    for demo in demos:
        mdp = build_mdp(demo.instance)
        pi = policy.policy(mdp, demo.horizon(policy.horizon_slack if horizon_slack is None else horizon_slack))
        for _ in range(runs):
            r = policy.rollout(mdp, rng, pi)
            solved += r.solved
            exact += r.solved and r.actions == demo.actions
    return {"runs": runs * len(demos), "solved": int(solved), "exact": int(exact)}


def leave_one_participant_out(demos: Sequence[Demonstration], config: PolicyConfig | None = None) -> dict:
    """Fit on all participants but one, roll out on the held-out one's demos; every participant in turn.

    Returns a JSON-ready report: per fold (participant, demos, runs, solved, exact) and the totals
    ``solved_share`` / ``exact_share`` over all held-out runs. ``config`` defaults to ``PolicyConfig()``.
    """
    config = PolicyConfig() if config is None else config
    participants = sorted({d.participant for d in demos}, key=lambda p: int(p[1:]) if p[1:].isdigit() else p)
    if len(participants) < 2:
        raise PredictError(f"leave-one-participant-out needs demonstrations of >= 2 participants, got {participants}")
    rng = np.random.default_rng(config.seed)
    folds = []
    for p in participants:
        train = [d for d in demos if d.participant != p]
        test = [d for d in demos if d.participant == p]
        policy = fit_policy(train, config)
        result = evaluate_rollouts(policy, test, config.rollouts_per_demo, rng)
        folds.append({"participant": p, "demos": len(test), **result})
    runs = sum(f["runs"] for f in folds)
    return {
        "task": config.task, "demos": len(demos), "participants": participants, "folds": folds,
        "runs": runs, "solved_share": sum(f["solved"] for f in folds) / runs,
        "exact_share": sum(f["exact"] for f in folds) / runs,
    }
