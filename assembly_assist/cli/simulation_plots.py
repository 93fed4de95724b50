"""Pictures of `assembly_assist simulate`: a timeline of one person and the arm, task times."""

from __future__ import annotations

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402

from assembly_assist.anticipation.methods import NO_ROBOT, ORACLE, REACTIVE  # noqa: E402

COLOURS = {'connect': '#4c72b0', 'fetch': '#dd8452', 'take': '#55a868', 'wait': '#c44e52',
           'stage': '#8172b3', 'handover': '#937860'}


def timeline_method(methods) -> str:
    """The method whose timeline is drawn: the first predictor, else the oracle, else any robot."""
    robots = [m for m in methods if m != NO_ROBOT]
    learned = [m for m in robots if m not in (ORACLE, REACTIVE)]
    return (learned or [m for m in robots if m == ORACLE] or robots or list(methods))[0]


def plot_simulation(report, timelines, path, title) -> None:
    """Write a PNG: the Gantt-like timeline of one user (top) and task time per method (bottom).

    The timeline shows the person without a robot (when ``none`` was simulated) and, for one
    robot method (``timeline_method``), the person and the arm: connections, own fetches,
    parts taken from the tray or the handover, waiting; the arm's staging and handover fetches.
    """
    methods = list(report['methods'])
    shown = timeline_method(methods)
    rows = []
    if NO_ROBOT in timelines and shown != NO_ROBOT:
        rows.append((f'person ({NO_ROBOT})', [s for s in timelines[NO_ROBOT]
                                              if s.actor == 'person']))
    rows.append((f'person ({shown})', [s for s in timelines[shown] if s.actor == 'person']))
    rows.append((f'arm ({shown})', [s for s in timelines[shown] if s.actor == 'arm']))
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(12, 7),
                                      gridspec_kw={'height_ratios': [1.3, 1]})
    seen = set()
    for row, (_name, segments) in enumerate(reversed(rows)):
        for segment in segments:
            label = segment.kind if segment.kind not in seen else None
            seen.add(segment.kind)
            top.barh(row, segment.end - segment.start, left=segment.start, height=0.6,
                     color=COLOURS[segment.kind], edgecolor='white', linewidth=0.5, label=label)
    top.set_yticks(range(len(rows)), [name for name, _ in reversed(rows)])
    top.set_xlabel('time (s)')
    top.set_title(f'{title}: user {report["timeline_user"]}')
    top.legend(loc='upper left', bbox_to_anchor=(1.0, 1.0), fontsize=8)
    means = [report['methods'][m]['task_time']['mean'] for m in methods]
    errors = [report['methods'][m]['task_time']['se'] for m in methods]
    bottom.bar(methods, means, yerr=errors, capsize=4, color='#4c72b0')
    for x, mean in enumerate(means):
        bottom.text(x, mean, f'{mean:.1f}', ha='center', va='bottom', fontsize=8)
    bottom.set_ylabel('task time (s), mean +/- se')
    bottom.set_title(f'task time per method, {report["n_users"]} users, leave-one-user-out')
    bottom.tick_params(axis='x', labelrotation=20)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
