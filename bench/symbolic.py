"""Benchmark of the symbolic layer on the paper-sized set-table problems.

For each problem (4 to 7 objects on the two shelves, goal on the table, with and
without human-carried objects) it times, in the same run:

* ``lgpjax``: grounding to bit masks, search, exact count of the tie-shortest
  skeletons and enumeration of the first ``--first`` (1000) of them;
* ``baseline``: a plain breadth-first search over frozensets of fact tuples written
  below, which keeps every shortest-path parent and enumerates all shortest paths
  (its count is the number it enumerates).

Both start from the parsed domain and problem. Times are medians over repeats
(``time.perf_counter``); the machine (``platform``, ``os.cpu_count()``, load average)
is printed and saved with the command line in ``bench/results/symbolic_<date>.json``.

    .venv/bin/python bench/symbolic.py               # all problems
    .venv/bin/python bench/symbolic.py --repeats 5 --problems set_table_7
"""

from __future__ import annotations

import argparse
import datetime as _dt
import itertools
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from lgpjax.paths import REPO_ROOT, configs_dir
from lgpjax.symbolic import ground, load_domain, load_problem, search
from lgpjax.symbolic.domain import WILDCARD

PROBLEMS = (
    "set_table_4",
    "set_table_5",
    "set_table_6",
    "set_table_7",
    "set_table_5_human",
    "set_table_6_human",
    "set_table_7_human",
)
TARGET_MS = 10.0


# --------------------------------------------------------------------------- baseline


def baseline_ground(domain, problem):
    """Grounded actions as (name, pre+, pre-, add, delete) frozensets; ``?*`` expanded over typed objects."""
    objects = problem.objects
    by_type = {t: sorted(o for o in objects if domain.is_subtype(objects[o], t)) for t in domain.types}
    actions = []
    for schema in domain.actions:
        choices = [by_type[t] if t is not None else sorted(objects) for _, t in schema.parameters]
        for combo in itertools.product(*choices):
            b = dict(zip((v for v, _ in schema.parameters), combo))

            def sub(atom):
                return (atom.predicate, *(b.get(x, x) for x in atom.args))

            deleted = set()
            for atom in schema.delete:
                pattern = sub(atom)
                slots = [by_type[t] if (x == WILDCARD and t is not None) else [x] for x, t in zip(pattern[1:], domain.predicates[pattern[0]])]
                for args in itertools.product(*slots):
                    deleted.add((pattern[0], *args))
            actions.append(
                ((schema.name, *combo), frozenset(map(sub, schema.pre_pos)), frozenset(map(sub, schema.pre_neg)),
                 frozenset(map(sub, schema.add)), frozenset(deleted))
            )
    return actions


def baseline_all_shortest(domain, problem):
    """Layered BFS keeping all shortest-path parents, then every shortest path enumerated (sorted)."""
    actions = baseline_ground(domain, problem)
    start = frozenset(problem.init)

    def is_goal(s):
        return problem.goal_pos <= s and not (problem.goal_neg & s)

    if is_goal(start):
        return 0, [()]
    depth = {start: 0}
    parents: dict = {start: []}
    layer = [start]
    d = 0
    goals = []
    while layer and not goals:
        d += 1
        nxt = []
        for s in layer:
            for name, pre, neg, add, dele in actions:
                if pre <= s and not (neg & s):
                    t = (s - dele) | add
                    seen = depth.get(t)
                    if seen is None:
                        depth[t] = d
                        parents[t] = [(s, name)]
                        nxt.append(t)
                    elif seen == d:
                        parents[t].append((s, name))
        goals = [t for t in nxt if is_goal(t)]
        layer = nxt
    paths: list = []

    def back(state, suffix):
        if state == start:
            paths.append(tuple(reversed(suffix)))
            return
        for p, name in parents[state]:
            suffix.append(name)
            back(p, suffix)
            suffix.pop()

    for g in goals:
        back(g, [])
    paths.sort()
    return d, paths


# --------------------------------------------------------------------------- timing


def median_ms(fn, repeats, clock=time.perf_counter):
    times = []
    out = None
    for _ in range(repeats):
        t0 = clock()
        out = fn()
        times.append((clock() - t0) * 1e3)
    return statistics.median(times), min(times), out


def machine():
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "cpu_count": os.cpu_count(),
        "load_average_1_5_15": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--problems", nargs="*", default=list(PROBLEMS), help="problem names under configs/problems")
    parser.add_argument("--repeats", type=int, default=21, help="repeats of the lgpjax timing (median reported)")
    parser.add_argument("--baseline-repeats", type=int, default=3, help="repeats of the baseline timing")
    parser.add_argument("--first", type=int, default=1000, help="number of skeletons enumerated")
    parser.add_argument("--out", default=None, help="JSON output path (default bench/results/symbolic_<date>.json)")
    args = parser.parse_args(argv)

    info = machine()
    print(f"machine: {info['platform']}, {info['processor']}, {info['cpu_count']} CPUs, "
          f"python {info['python']}, numpy {info['numpy']}, load {info['load_average_1_5_15']}")
    domain = load_domain(configs_dir() / "domains" / "set_table.pddl")
    durative = load_domain(configs_dir() / "domains" / "set_table_durative.pddl")
    rows = []
    header = (f"{'problem':18s} {'L':>3s} {'count':>6s} {'states':>6s} {'no-sym':>6s} {'search+1k':>10s} {'(cpu)':>8s} "
              f"{'forced':>8s} {'dijkstra':>9s} {'+ground':>9s} {'baseline':>10s} {'ratio':>7s}")
    print(header)
    for name in args.problems:
        problem = load_problem(configs_dir() / "problems" / f"{name}.pddl", domain)
        task = ground(domain, problem)

        def ours():
            result = search(task)
            return result, list(result.skeletons(args.first))

        def ours_with_grounding():
            result = search(ground(domain, problem))
            return result, list(result.skeletons(args.first))

        ours()  # warm-up (imports, caches)
        t_search, t_search_min, (result, first) = median_ms(ours, args.repeats)
        t_total, t_total_min, _ = median_ms(ours_with_grounding, args.repeats)
        t_cpu, _, _ = median_ms(ours, args.repeats, clock=time.process_time)
        t_ground, _, _ = median_ms(lambda: ground(domain, problem), args.repeats)
        t_base, t_base_min, (length, paths) = median_ms(lambda: baseline_all_shortest(domain, problem), args.baseline_repeats)
        assert length == result.length and len(paths) == result.count, (name, length, len(paths), result.count)
        assert paths[: args.first] == first, f"{name}: first skeletons differ from the baseline"
        no_sym, _, r2 = median_ms(lambda: (lambda r: (r, list(r.skeletons(args.first))))(search(task, symmetry=False)), max(3, args.repeats // 4))
        with_sym, _, r3 = median_ms(lambda: (lambda r: (r, list(r.skeletons(args.first))))(search(task, symmetry=True)), max(3, args.repeats // 4))
        assert r2[0].count == r3[0].count == result.count and r2[1] == r3[1] == first
        t_other = with_sym if not result.symmetry_classes else no_sym
        durative_task = ground(durative, load_problem(configs_dir() / "problems" / f"{name}.pddl", durative))
        t_dij, _, (r4, first4) = median_ms(
            lambda: (lambda r: (r, list(r.skeletons(args.first))))(search(durative_task, "dijkstra")), max(3, args.repeats // 4)
        )
        assert r4.count == result.count and r4.length == result.length
        ratio = t_base / t_total
        row = {
            "problem": name,
            "length": result.length,
            "count": result.count,
            "enumerated": len(first),
            "states_settled": result.n_settled,
            "states_settled_without_symmetry": r2[0].n_settled,
            "lgpjax_search_count_enumerate_ms_median": t_search,
            "lgpjax_search_count_enumerate_ms_min": t_search_min,
            "lgpjax_search_count_enumerate_cpu_ms_median": t_cpu,
            "symmetry_used": bool(result.symmetry_classes),
            "symmetry_classes": [list(c) for c in result.symmetry_classes],
            "lgpjax_without_symmetry_ms_median": no_sym,
            "lgpjax_with_symmetry_forced_ms_median": with_sym,
            "lgpjax_ground_ms_median": t_ground,
            "lgpjax_dijkstra_durative_ms_median": t_dij,
            "dijkstra_cost": int(r4.cost),
            "lgpjax_ground_search_count_enumerate_ms_median": t_total,
            "lgpjax_ground_search_count_enumerate_ms_min": t_total_min,
            "baseline_ms_median": t_base,
            "baseline_ms_min": t_base_min,
            "ratio_baseline_over_lgpjax": ratio,
            "meets_10ms_target": t_search < TARGET_MS,
        }
        rows.append(row)
        print(f"{name:18s} {result.length:3d} {result.count:6d} {result.n_settled:6d} {r2[0].n_settled:6d} "
              f"{t_search:8.2f}ms {t_cpu:6.2f}ms {t_other:6.2f}ms {t_dij:7.2f}ms {t_total:7.2f}ms {t_base:8.1f}ms {ratio:6.1f}x")
    print("states: states (orbits where the symmetry reduction is used) settled, no-sym: states settled without it;")
    print("forced: wall median with the other choice of symmetry (on where auto left it off and vice versa);")
    print("search+1k: wall median of search + exact count + first skeletons (grounded task), (cpu): its process-time median;")
    print("dijkstra: the same with --search dijkstra on the durative domain (move 30, pick 5, place 5);")
    print("+ground: the same from the parsed problem (grounding included);")
    print("baseline: frozenset BFS enumerating all shortest paths, from the parsed problem; ratio = baseline / +ground.")
    print(f"target: < {TARGET_MS} ms for search+1k on the 7-object problem (medians).")
    date = _dt.date.today().isoformat()
    out = Path(args.out) if args.out else REPO_ROOT / "bench" / "results" / f"symbolic_{date}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    record = {
        "benchmark": "bench/symbolic.py",
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
        "date": _dt.datetime.now().isoformat(timespec="seconds"),
        "machine": info,
        "repeats": args.repeats,
        "baseline_repeats": args.baseline_repeats,
        "first": args.first,
        "results": rows,
    }
    out.write_text(json.dumps(record, indent=2) + "\n")
    print(f"saved {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
