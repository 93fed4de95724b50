"""Pictures: dendrograms (Sec. III-B), event sequences (Fig. 4), accuracy (Fig. 6)."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
from scipy.cluster.hierarchy import dendrogram  # noqa: E402


def _short(label):
    return '+'.join(p.replace('_', ' ') for p in label) if label else 'NOOP'


def _initials(step):
    """A compact name of a step set: initials of its part types ('LS' = long + short), '.' NOOP."""
    return ''.join(p[0].upper() for p in step) if step else '.'


def _steps_text(steps):
    return ' '.join(_initials(step) for step in steps)


def plot_dendrogram(clustering, title, path, leaf_text):
    """Dendrogram of a Clustering with its chosen threshold; leaves named by ``leaf_text``."""
    fig, ax = plt.subplots(figsize=(10, 5))
    leaves = len(clustering.sequences)
    names = [
        f'{leaf_text(s)}  (x{n}, c{c})'
        for s, n, c in zip(clustering.sequences, clustering.counts, clustering.leaf_cluster)
    ]
    if leaves >= 2:
        dendrogram(
            clustering.tree,
            labels=names,
            orientation='right',
            ax=ax,
            color_threshold=clustering.threshold + 1e-9,
            leaf_font_size=7,
        )
        ax.axvline(
            clustering.threshold,
            color='k',
            linestyle='--',
            label=f'threshold {clustering.threshold:g} (CH {clustering.score:.3g})',
        )
        ax.legend(loc='lower right')
    else:
        ax.text(0.5, 0.5, names[0] if names else 'no data', ha='center', transform=ax.transAxes)
    ax.set_xlabel(
        'modified Levenshtein distance (linkage)'
        + ('; steps: initials of part types, . = NOOP' if leaf_text is _steps_text else '')
    )
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_event_sequences(model, path):
    """Each training person's events as coloured bars over time steps, grouped by cluster."""
    people = model.people
    clusters = model.high.person_cluster
    order = sorted(range(len(people)), key=lambda i: (clusters[i], people[i].labels))
    labels = sorted({e.label for p in people for e in p.events})
    colours = plt.get_cmap('tab10')
    fig, ax = plt.subplots(figsize=(10, 0.3 * len(people) + 1.5))
    for row, index in enumerate(order):
        for event in people[index].events:
            ax.barh(
                row,
                event.stop - event.start,
                left=event.start,
                height=0.8,
                color=colours(labels.index(event.label) % 10),
                edgecolor='white',
            )
    ax.set_yticks(range(len(order)))
    ax.set_yticklabels([f'{model.demos[i].user} (c{clusters[i]})' for i in order], fontsize=7)
    ax.invert_yaxis()
    handles = [plt.Rectangle((0, 0), 1, 1, color=colours(k % 10)) for k in range(len(labels))]
    ax.legend(
        handles,
        [_short(lab) for lab in labels],
        loc='upper center',
        bbox_to_anchor=(0.5, -0.08),
        ncol=min(4, len(labels)),
        fontsize=8,
    )
    ax.set_xlabel('time step (primary action)')
    ax.set_title(
        f'{model.task.name}: event sequences of {len(people)} people by high-level cluster'
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _accuracy_panel(ax, results, steps):
    """One method's curve per entry of ``results`` (method -> summary): accuracy at each step."""
    for method, result in results.items():
        curve = [math.nan if a is None else a for a in result['per_timestep']]
        ax.plot(
            range(1, len(curve) + 1),
            curve,
            marker='o',
            markersize=3,
            label=f'{method} ({result["mean"]:.3f})',
        )
    ax.set_xlim(0.5, steps + 0.5)
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)


def plot_accuracy(report, path, title=''):
    """Accuracy of every method at each time step (like the paper's Fig. 6).

    With a horizon (``evaluate --horizon K``), one panel per k = 1..K below it: the accuracy
    of the prediction k steps ahead at each time step predicted, and a last panel with each
    method's mean accuracy against k (standard errors as bars).
    """
    methods = report['methods']
    horizon = len(next(iter(methods.values())).get('horizon', {'1': None}))
    steps = max(len(r['per_timestep']) for r in methods.values())
    title = title or f'leave-one-user-out, {report["n_users"]} users, {report["trials"]} trials'
    if horizon == 1:
        fig, ax = plt.subplots(figsize=(9, 4.5))
        _accuracy_panel(ax, methods, steps)
        ax.set_xlabel('time step t (predicting the step set before primary action t)')
        ax.set_ylabel('accuracy')
        ax.set_title(title)
    else:
        columns = 2
        rows = math.ceil((horizon + 1) / columns)
        fig, axes = plt.subplots(rows, columns, figsize=(12, 3.4 * rows), squeeze=False)
        for k in range(1, horizon + 1):
            ax = axes.flat[k - 1]
            _accuracy_panel(ax, {m: r['horizon'][str(k)] for m, r in methods.items()}, steps)
            ax.set_title(f'k = {k} steps ahead (predicted after primary action t - {k})'
                         if k > 1 else 'next step (k = 1)', fontsize=10)
            ax.set_xlabel('time step t predicted')
            ax.set_ylabel('accuracy')
        ax = axes.flat[horizon]
        ks = range(1, horizon + 1)
        for method, result in methods.items():
            ax.errorbar(ks, [result['horizon'][str(k)]['mean'] for k in ks],
                        yerr=[result['horizon'][str(k)]['se'] for k in ks],
                        marker='o', markersize=3, capsize=3, label=method)
        ax.set_xticks(list(ks))
        ax.set_xlabel('k (steps ahead)')
        ax.set_ylabel('mean accuracy over users')
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        ax.set_title('mean accuracy k steps ahead', fontsize=10)
        for ax in axes.flat[horizon + 1:]:
            ax.set_visible(False)
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_model(model, out_dir):
    """Write the high-level dendrogram, one low-level dendrogram per event and the event bars."""
    from pathlib import Path

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = [out / 'high_level_dendrogram.png', out / 'event_sequences.png']
    plot_dendrogram(
        model.high,
        f'{model.task.name}: high-level clusters (event sequences)',
        written[0],
        lambda s: ' > '.join(_short(lab) for lab in s),
    )
    plot_event_sequences(model, written[1])
    for (label, occurrence), (_, clustering) in model.low.items():
        name = f'low_level_{"+".join(label) or "NOOP"}_{occurrence}.png'
        plot_dendrogram(
            clustering,
            f'{model.task.name}: low-level clusters of event {_short(label)} #{occurrence + 1}',
            out / name,
            _steps_text,
        )
        written.append(out / name)
    return written
