"""`assembly_assist bench collision`: time to check a whole fetch for collisions.

Every slot of every part of both tasks is planned once and checked REPEATS times; printed are
the check's median and max time per fetch, how many samples it placed by FK and how many FCL
distance queries it made (against the pairs x samples a check of every sample would make),
and the verdict. The target (issue 10) is under 10 ms per fetch.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from assembly_assist.planner.collision import CollisionChecker, CollisionError
from assembly_assist.planner.fetch_planner import FetchPlanner
from assembly_assist.planner.workcell import load_workcell

REPEATS = 20


def run(args=None) -> int:
    """Print the collision-check benchmark; args are ignored. Exit code 0."""
    cell = load_workcell()
    medians, maxima = [], []
    for task in cell.tasks:
        planner = FetchPlanner.from_files(task=task)
        checker = CollisionChecker(planner.arm, planner.workcell, task)
        print(f'task {task}: check time per fetch (ms), {REPEATS} runs each')
        print(
            f'  {"part":<14}{"slot":>5}{"samples":>8}{"FK":>5}{"FCL":>6}{"naive":>8}'
            f'{"median":>8}{"max":>7}   verdict'
        )
        for part, spec in planner.parts.items():
            for slot in range(len(spec.slots)):
                trajectory = planner.plan(part, slot=slot)
                times, stats, verdict = [], None, 'clear'
                for _ in range(REPEATS):
                    started = time.perf_counter()
                    try:
                        stats = checker.check(trajectory)
                    except CollisionError as exc:
                        verdict = str(exc)
                    times.append((time.perf_counter() - started) * 1e3)
                pairs = len(checker.scene(trajectory)[2])
                placed = f'{stats.samples:>5}{stats.distance_queries:>6}' if stats else ' ' * 11
                print(
                    f'  {part:<14}{slot:>5}{len(trajectory.times):>8}{placed}'
                    f'{pairs * len(trajectory.times):>8}{np.median(times):8.2f}'
                    f'{max(times):7.2f}   {verdict}'
                )
                medians.append(np.median(times))
                maxima.append(max(times))
    print(
        f'\nall {len(medians)} fetches: median of the per-fetch medians '
        f'{np.median(medians):.2f} ms, largest median {max(medians):.2f} ms, '
        f'largest single check {max(maxima):.2f} ms (target: under 10 ms)'
    )
    return 0


def main() -> int:
    """Run the benchmark as a script (python -m assembly_assist.bench.collision)."""
    return run()


if __name__ == '__main__':
    sys.exit(main())
