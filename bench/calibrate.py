"""Calibration table of the scenarios: median over seeded crossings with a bot operator.

python bench/calibrate.py [--seeds 10] [--operator best-response]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

# bench/sim.py is named like the package: keep bench/ off the import path.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]

from sim import bot_operator, run_episode, scenario_config  # noqa: E402


def calibrate(scenario: str, seeds: int, operator: str) -> dict[str, float]:
    results = [
        run_episode(scenario_config(scenario), s, bot_operator(operator, s))[0]
        for s in range(seeds)
    ]
    games = [g for m in results for g in m["games_per_conflict"]]
    return {
        "crowd": scenario_config(scenario).crowd.size,
        "conflicts": statistics.median(m["conflicts"] for m in results),
        "games": statistics.median(games) if games else 0.0,
        "games_lo": min(games) if games else 0,
        "games_hi": max(games) if games else 0,
        "mission_time": statistics.median(m["mission_time_s"] for m in results),
        "contacts": statistics.median(m["contacts"] for m in results),
        "goal": sum(m["outcome"] == "goal" for m in results) / len(results),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--operator", default="best-response")
    args = parser.parse_args()
    print(
        f"| scenario | crowd | conflicts/crossing | games/conflict median (range) "
        f"| mission time s | contacts | goal reached |  ({args.seeds} seeds, {args.operator})"
    )
    print("|---|---|---|---|---|---|---|")
    for scenario in ("a", "b", "c", "d"):
        start = time.perf_counter()
        r = calibrate(scenario, args.seeds, args.operator)
        print(
            f"| {scenario} | {r['crowd']} | {r['conflicts']:.1f} | {r['games']:.1f} "
            f"({r['games_lo']}–{r['games_hi']}) | {r['mission_time']:.1f} | {r['contacts']:.1f} "
            f"| {r['goal']:.0%} |  <!-- {time.perf_counter() - start:.0f} s -->",
            flush=True,
        )


if __name__ == "__main__":
    main()
