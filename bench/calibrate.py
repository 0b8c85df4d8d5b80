"""Calibration of the scenarios against issue 11's targets: medians over seeded crossings.

    python bench/calibrate.py                      # a-d x hawk, dove, best-response, 10 seeds
    python bench/calibrate.py --seeds 3 --scenarios b --markdown     # a quick look
    python bench/calibrate.py --json calibration.json

Per scenario and operator: goal reached, mission time, time delay, social cost per
crossing and per conflict, contacts, conflicts per crossing, games per conflict (median;
share of single-game and of capped conflicts), the shares of Hawk-Dove-shaped games
(RDC < RCC and RCD < RDD), of conflicts holding one, of games with RCC = RCD and of D
moves; a verdict against the targets. Then the crowd's speed against Voronoi density
(PedPy, bench/fundamental_diagram.py) beside Weidmann's fundamental diagram. Crossings
run over at most two processes.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

# bench/sim.py is named like the package: keep bench/ off the import path, put the
# checkout on it (bench/ is then importable as a namespace package).
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]
if str(_HERE.parent) not in sys.path:
    sys.path.insert(0, str(_HERE.parent))

import pandas as pd  # noqa: E402

from bench import calibration_metrics as cm  # noqa: E402
from bench import fundamental_diagram as fd  # noqa: E402
from sim import DecisionRequest, EpisodeEnd, World, bot_operator, scenario_config  # noqa: E402
from sim.runner import decision_row  # noqa: E402

SCENARIOS = ("a", "b", "c", "d")


def crossing(job: tuple[str, str, int, bool]) -> dict[str, Any]:
    """One seeded crossing: its figures and, if asked, the crowd's area samples."""
    scenario, operator, seed, measure_crowd = job
    config = scenario_config(scenario)
    world = World(config).reset(seed=seed)
    bot = bot_operator(operator, seed)
    stride = max(1, round(fd.FRAME_INTERVAL_S / config.dt))
    recorder = fd.TrajectoryRecorder()
    rows: list[dict[str, Any]] = []
    last_frame = -1
    start = time.perf_counter()
    while True:
        # Step to the next 0.1 s mark (a game may stop it earlier): recording reads the
        # snapshot between steps, exactly as the server's frame loop does.
        event = world.advance(max_steps=stride - world.steps % stride)
        if isinstance(event, EpisodeEnd):
            break
        if isinstance(event, DecisionRequest):
            move = bot.decide(event)
            rows.append(decision_row(event, move, "bot"))
            world.decide(move)
            continue
        if measure_crowd and world.steps % stride == 0 and world.steps // stride != last_frame:
            last_frame = world.steps // stride
            recorder.record(last_frame, world.snapshot())
    sim_wall = time.perf_counter() - start
    figures = cm.run_figures(event.metrics, rows, config.game.max_games)
    figures.update(scenario=scenario, operator=operator, seed=seed, wall_s=sim_wall)
    figures["disagreements"] = cm.cross_checks(event.metrics, rows)
    samples: list[tuple[str, int, float, float, float]] = []
    if measure_crowd:
        floor = fd.walkable_polygon(world.market.width, world.market.height, world.market.stalls)
        areas = fd.measurement_areas(fd.BAZAAR_AREAS, floor)
        table = fd.area_samples(recorder.frame(), floor, areas)
        samples = list(table.itertuples(index=False, name=None))
    return {"figures": figures, "crowd_samples": samples}


def run_all(
    jobs: Sequence[tuple[str, str, int, bool]], processes: int, progress: Callable[[str], None]
) -> list[dict[str, Any]]:
    results = []
    if processes <= 1:
        mapped = map(crossing, jobs)
        for r in mapped:
            results.append(r)
            progress(_progress_line(r, len(results), len(jobs)))
        return results
    with multiprocessing.get_context("spawn").Pool(processes) as pool:
        for r in pool.imap(crossing, jobs):
            results.append(r)
            progress(_progress_line(r, len(results), len(jobs)))
    return results


def _progress_line(result: dict[str, Any], done: int, total: int) -> str:
    f = result["figures"]
    return f"[{done}/{total}] {f['scenario']} {f['operator']} seed {f['seed']}: {f['wall_s']:.1f} s"


# -- tables -------------------------------------------------------------------------

OPERATOR_COLUMNS = (
    "scenario",
    "operator",
    "goal",
    "mission time s",
    "delay s",
    "social/crossing",
    "social/conflict",
    "contacts",
    "conflicts",
    "games/conflict",
    "1-game",
    "capped",
    "HD games",
    "conflicts w/ HD",
    "RCC=RCD",
    "D moves",
    "verdict",
)


def _num(value: float | None, fmt: str = ".1f") -> str:
    return "—" if value is None else format(value, fmt)


def _pct(value: float | None) -> str:
    return "—" if value is None else f"{100 * value:.0f} %"


def operator_rows(
    summaries: dict[str, dict[str, dict[str, Any]]], targets: list[cm.Target]
) -> list[list[str]]:
    rows = []
    for scenario, by_op in summaries.items():
        for operator, s in by_op.items():
            mine = [t for t in targets if t.scenario == scenario and t.operator == operator]
            rows.append(
                [
                    scenario,
                    operator,
                    f"{s['goal']}/{s['runs']}",
                    _num(s["mission_time"]),
                    _num(s["time_delay"]),
                    _num(s["social_per_crossing"], ".0f"),
                    _num(s["social_per_conflict"]),
                    _num(s["contacts"], "g"),
                    _num(s["conflicts"], "g"),
                    _num(s["games_median"], "g"),
                    _pct(s["single_game"]),
                    _pct(s["capped"]),
                    _pct(s["hd_games"]),
                    _pct(s["hd_conflicts"]),
                    _pct(s["flat_c"]),
                    _pct(s["d_moves"]),
                    cm.verdict(mine) or "—",
                ]
            )
    return rows


CROWD_COLUMNS = (
    "scenario",
    "density bin /m²",
    "samples",
    "mean density",
    "walking speed m/s",
    "walkers < 0.2 m/s",
    "Weidmann m/s",
    "difference",
    "verdict",
)


def crowd_rows(crowd: dict[str, list[dict[str, Any]]]) -> list[list[str]]:
    rows = []
    for scenario, table in crowd.items():
        for b in table:
            has = b["samples"] > 0
            if not has:
                continue
            if b["ok"] is None:
                judged = f"too few (< {fd.MIN_BIN_SAMPLES})" if has else ""
            else:
                judged = "ok" if b["ok"] else "miss"
            rows.append(
                [
                    scenario,
                    f"{b['lo']:.1f}–{b['hi']:.1f}",
                    str(b["samples"]),
                    _num(b.get("density"), ".2f") if has else "—",
                    _num(b.get("speed"), ".2f") if has else "—",
                    _pct(b.get("slow_share")) if has else "—",
                    _num(b.get("weidmann"), ".2f") if has else "—",
                    f"{100 * b['relative_difference']:+.0f} %" if has else "—",
                    judged,
                ]
            )
    return rows


def render(header: Sequence[str], rows: Sequence[Sequence[str]], markdown: bool) -> str:
    if markdown:
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join(r) + " |" for r in rows]
        return "\n".join(lines)
    widths = [max(len(h), *(len(r[k]) for r in rows)) for k, h in enumerate(header)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    return "\n".join(
        [fmt.format(*header), fmt.format(*("-" * w for w in widths))]
        + [fmt.format(*r) for r in rows]
    )


# -- the whole calibration ------------------------------------------------------------


def crowd_targets(crowd: dict[str, list[dict[str, Any]]]) -> list[cm.Target]:
    out = []
    for scenario, table in crowd.items():
        judged = [b for b in table if b["ok"] is not None]
        misses = [f"{b['lo']:.1f}–{b['hi']:.1f}" for b in judged if not b["ok"]]
        detail = ", ".join(
            f"{b['lo']:.1f}–{b['hi']:.1f}: {b['speed']:.2f} vs {b['weidmann']:.2f}" for b in judged
        )
        out.append(
            cm.Target(
                scenario,
                "crowd",
                "crowd speed " + (", ".join(misses) if misses else ""),
                "walking speed within 20 % of Weidmann up to 1 /m², free flow >= 1.1 m/s "
                f"({detail})",
                None if not judged else not misses,
            )
        )
    return out


def calibrate(args: argparse.Namespace) -> dict[str, Any]:
    jobs = [
        (sc, op, seed, args.crowd_operator in ("all", op))
        for sc in args.scenarios
        for op in args.operators
        for seed in range(args.first_seed, args.first_seed + args.seeds)
    ]
    started = time.perf_counter()
    progress = (
        (lambda line: print(line, file=sys.stderr, flush=True))
        if args.progress
        else (lambda line: None)
    )
    results = run_all(jobs, min(2, args.processes), progress)
    wall = time.perf_counter() - started
    runs = [r["figures"] for r in results]
    summaries = {
        sc: {
            op: cm.summarise([r for r in runs if r["scenario"] == sc and r["operator"] == op])
            for op in args.operators
        }
        for sc in args.scenarios
    }
    crowd = {}
    for sc in args.scenarios:
        samples = [
            s
            for r, job in zip(results, jobs, strict=True)
            if job[0] == sc
            for s in r["crowd_samples"]
        ]
        if samples:
            frame = pd.DataFrame(samples, columns=fd.SAMPLE_COLUMNS)
            crowd[sc] = fd.speed_density_table(frame)
    targets = cm.all_targets(summaries) + crowd_targets(crowd)
    return {
        "settings": {
            "scenarios": list(args.scenarios),
            "operators": list(args.operators),
            "seeds": list(range(args.first_seed, args.first_seed + args.seeds)),
            "crowd_measured_on": args.crowd_operator,
            "processes": min(2, args.processes),
            "model": args.label or _commit(),
        },
        "wall_s": wall,
        "load_average": os.getloadavg(),
        "summaries": summaries,
        "crowd": crowd,
        "targets": [t.__dict__ for t in targets],
        "runs": runs,
    }


def _commit() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=_HERE,
            capture_output=True,
            text=True,
            check=True,
        )
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--", "sim"],
            cwd=_HERE.parent,
            capture_output=True,
            text=True,
        ).stdout.strip()
        return "commit " + out.stdout.strip() + (" (sim/ modified)" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _crowd_source(operator: str) -> str:
    return "runs of every operator" if operator == "all" else f"{operator} runs"


def report(result: dict[str, Any], markdown: bool) -> str:
    targets = [cm.Target(**t) for t in result["targets"]]
    st = result["settings"]
    n = len(st["seeds"])
    lines = [
        f"Medians over {n} seeds ({st['seeds'][0]}–{st['seeds'][-1]}) per scenario and operator; "
        f"model: {st['model']}.",
        "",
        render(OPERATOR_COLUMNS, operator_rows(result["summaries"], targets), markdown),
        "",
        f"Crowd: walking pedestrians' speed by Voronoi density (PedPy; {len(fd.BAZAAR_AREAS)} "
        f"measurement areas in aisles; positions every {fd.FRAME_INTERVAL_S} s; cells cut off at "
        f"{fd.CUTOFF_RADIUS} m; speed over ±{fd.SPEED_FRAME_STEP} frames), pooled over the "
        f"{_crowd_source(st['crowd_measured_on'])}; "
        "Weidmann v(ρ) = 1.34·(1 − exp(−1.913·(1/ρ − 1/5.4))) at the bin's mean density; "
        "bins with no sample are not shown.",
        "",
        render(CROWD_COLUMNS, crowd_rows(result["crowd"]), markdown),
        "",
        "Targets (issue 11):",
    ]
    bullet = "- " if markdown else "  "
    for t in targets:
        mark = {True: "ok  ", False: "MISS", None: "n/a "}[t.ok]
        lines.append(f"{bullet}{mark} {t.scenario} {t.operator}: {t.text}")
    disagreeing = [r for r in result["runs"] if r.get("disagreements")]
    lines.append(
        f"{bullet}the world's own game counts agree with the recorded rows in "
        f"{len(result['runs']) - len(disagreeing)}/{len(result['runs'])} crossings"
        + (
            ": "
            + "; ".join(
                f"{r['scenario']} {r['operator']} seed {r['seed']}: "
                + ", ".join(r["disagreements"])
                for r in disagreeing[:5]
            )
            if disagreeing
            else ""
        )
    )
    load = ", ".join(f"{v:.2f}" for v in result["load_average"])
    lines += [
        "",
        f"{len(result['runs'])} crossings in {result['wall_s']:.0f} s wall over "
        f"{st['processes']} processes; load average {load}.",
    ]
    return "\n".join(lines)


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seeds", type=int, default=10, help="crossings per scenario and operator")
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--scenarios", default="abcd", help="e.g. 'b' or 'bc' (default abcd)")
    parser.add_argument(
        "--operators", default=",".join(cm.OPERATORS), help="comma-separated bot names"
    )
    parser.add_argument(
        "--crowd-operator",
        default="best-response",
        help="whose runs the crowd is measured on: an operator's name, 'all' or 'none'",
    )
    parser.add_argument("--processes", type=int, default=2, help="at most 2")
    parser.add_argument(
        "--label", default="", help="what the model is (default: the checkout's git commit)"
    )
    parser.add_argument("--markdown", action="store_true", help="Markdown tables for the README")
    parser.add_argument("--json", type=Path, help="also write every figure to this JSON file")
    parser.add_argument(
        "--quiet", dest="progress", action="store_false", help="no progress on stderr"
    )
    args = parser.parse_args(argv)
    args.scenarios = tuple(args.scenarios.replace(",", ""))
    unknown = sorted(set(args.scenarios) - set(SCENARIOS))
    if unknown:
        parser.error(f"unknown scenario(s): {', '.join(unknown)}; known: {', '.join(SCENARIOS)}")
    args.operators = tuple(o for o in args.operators.split(",") if o)
    for op in args.operators:
        try:
            bot_operator(op, 0)
        except ValueError as exc:
            parser.error(str(exc))
    if args.seeds < 1:
        parser.error("--seeds must be >= 1")
    if args.processes < 1:
        parser.error("--processes must be >= 1")
    return args


def main(argv: Sequence[str] | None = None) -> None:
    args = parse_args(argv)
    result = calibrate(args)
    print(report(result, args.markdown))
    if args.json:
        args.json.write_text(json.dumps(result, indent=1, default=float) + "\n")


if __name__ == "__main__":
    main()
