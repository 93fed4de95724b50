"""``assembly_assist bench engine``: training time, memory peak and online update latency.

For each size, generated bookcase demonstrations (seed 1) are trained on, then held-out generated
people (seed 2) are fed one action at a time to an OnlineSession; the latency of one update is the
time of ``OnlineSession.add`` of a primary action (the action in, the prediction out). The latency
of ``Predictor.predict_steps`` with horizon ``HORIZON`` is timed after every history of the same
people (what infer_node adds for ``/assembly/predicted_steps``).
"""
from __future__ import annotations

import random
import statistics
import time
import tracemalloc

import numpy as np
from tqdm import tqdm

from assembly_assist.io.resources import BOOKCASE_TASK, bundled_path
from assembly_assist.io.task_file import load_task
from assembly_assist.method.bookcase import generate_users
from assembly_assist.method.model import train
from assembly_assist.method.predictors import make_predictor
from assembly_assist.method.session import PRIMARY, OnlineSession
from assembly_assist.method.steps import StepSequence, event_labels, split_steps

HELD_OUT = 60
HORIZON = 3


def _latencies(model, predictor, people):
    session = OnlineSession(model, seed=0, predictor=predictor)
    latencies = []
    for demo in people:
        session.reset()
        for token in demo.tokens:
            start = time.perf_counter()
            if session.add(token).kind == PRIMARY:
                latencies.append(time.perf_counter() - start)
    return np.array(latencies)


def _steps_latencies(predictor, people):
    rng = random.Random(0)
    latencies = []
    for person in people:
        for t in range(len(person.steps)):
            history = StepSequence(person.primaries[:t], person.steps[:t], person.part_steps[:t])
            start = time.perf_counter()
            predictor.predict_steps(history, HORIZON, rng)
            latencies.append(time.perf_counter() - start)
    return np.array(latencies)


def bench_size(task, size, held_out):
    """Train on ``size`` generated people and time online updates on ``held_out``.

    Training time and memory peak cover both stages and the inference index; the peak is
    measured with tracemalloc (numpy included) in a second, untimed run, as tracing slows Python.
    """
    demos = generate_users(size, seed=1)
    distinct = len({event_labels(split_steps(d.tokens, task).part_steps) for d in demos})
    start = time.perf_counter()
    model = train(task, demos)
    predictor = make_predictor(model)
    seconds = time.perf_counter() - start
    tracemalloc.start()
    make_predictor(train(task, demos))
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    _latencies(model, predictor, held_out[:5])          # warm-up: the same predictor's caches
    latencies = _latencies(model, predictor, held_out)
    steps = _steps_latencies(predictor, [split_steps(d.tokens, task) for d in held_out])
    return {'size': size, 'distinct_event_sequences': distinct, 'train_s': seconds,
            'peak_mib': peak / 2**20, 'updates': len(latencies),
            'median_ms': statistics.median(latencies) * 1e3,
            'p99_ms': float(np.percentile(latencies, 99)) * 1e3,
            'steps_median_ms': statistics.median(steps) * 1e3,
            'steps_p99_ms': float(np.percentile(steps, 99)) * 1e3}


def run(args):
    """Print the engine benchmark table for ``args.sizes``."""
    task = load_task(bundled_path(BOOKCASE_TASK))
    held_out = generate_users(HELD_OUT, seed=2)
    rows = [bench_size(task, size, held_out)
            for size in tqdm(args.sizes, desc='bench engine', unit='size')]
    print(f'bookcase task, 32 primary actions; {HELD_OUT} held-out generated people')
    print(f"{'demos':>7} {'distinct ev.seq':>15} {'train s':>8} {'peak MiB':>9} "
          f"{'updates':>8} {'median ms':>10} {'p99 ms':>8} "
          f"{f'H={HORIZON} median ms':>16} {f'H={HORIZON} p99 ms':>13}")
    for row in rows:
        print(f"{row['size']:>7} {row['distinct_event_sequences']:>15} {row['train_s']:>8.2f} "
              f"{row['peak_mib']:>9.1f} {row['updates']:>8} {row['median_ms']:>10.3f} "
              f"{row['p99_ms']:>8.3f} {row['steps_median_ms']:>16.3f} "
              f"{row['steps_p99_ms']:>13.3f}")
    return 0
