"""`assembly_assist bench simulate`: the runtime of `simulate`, 23 people x every method.

Times the leave-one-user-out simulation of the bundled shelf game with every method of
``anticipation.methods.SIMULATION_METHODS``, once with constant fetch times (the simulation and
the training alone) and once with the bundled workcell's planner (its plans cached per start
place, part, slot and destination). The target (issue 9): under 30 s on a 2-core machine.
"""
from __future__ import annotations

import time

from assembly_assist.anticipation.fetch_times import ConstantFetchTimes, PlannerFetchTimes
from assembly_assist.anticipation.methods import DEFAULT_HORIZON, SIMULATION_METHODS
from assembly_assist.anticipation.simulation import simulate
from assembly_assist.anticipation.timing import timing_model
from assembly_assist.io.demonstrations import load_demonstrations
from assembly_assist.io.resources import SHELF_GAME_DEMOS, SHELF_GAME_TASK, bundled_path
from assembly_assist.io.task_file import load_task
from assembly_assist.planner.fetch_planner import FetchPlanner

TARGET_SECONDS = 30.0


def run(args=None) -> int:
    """Print the runtimes; args are ignored. Exit code 0."""
    task = load_task(bundled_path(SHELF_GAME_TASK))
    demos = load_demonstrations([bundled_path(SHELF_GAME_DEMOS)], task)
    timing = timing_model(task)
    users = len({d.user for d in demos})
    print(f'simulate, shelf game: {users} users x {len(SIMULATION_METHODS)} methods '
          f'({",".join(SIMULATION_METHODS)}), H = {DEFAULT_HORIZON}; target < '
          f'{TARGET_SECONDS:g} s')
    started = time.perf_counter()
    simulate(task, demos, SIMULATION_METHODS, ConstantFetchTimes(8.0), timing, progress=False)
    print(f'  constant fetch times (8 s):        {time.perf_counter() - started:6.2f} s')
    started = time.perf_counter()
    planner = FetchPlanner.from_files(task=task.name)
    built = time.perf_counter() - started
    times = PlannerFetchTimes(planner, task.parts)
    simulate(task, demos, SIMULATION_METHODS, times, timing, progress=False)
    total = time.perf_counter() - started
    print(f'  planner fetch times (bundled cell): {total:6.2f} s '
          f'(planner build {built:.2f} s, {times.planned} fetches planned)')
    verdict = 'meets' if total < TARGET_SECONDS else 'misses'
    print(f'  {verdict} the target with the planner')
    return 0
