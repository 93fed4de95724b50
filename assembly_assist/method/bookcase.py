"""Synthetic people assembling the reconstructed IKEA bookcase (paper Sec. IV, user study).

The task (config/tasks/bookcase.yaml) has three sub-tasks, each one event at part level:
connectors (C: insert 8 connectors), frame (F: join the top and bottom boards to both side
boards) and shelves (S: screw 5 shelves to the side boards, two screws per side). A person is
drawn with the preferences the paper reports:

- high level: one of three dominant event orders (C F S, F C S, F S C), or, with probability
  ``p_outlier``, an order of no cluster (another permutation, or the shelves split in two
  events around another sub-task);
- low level: within the shelves event, both sides of each shelf in turn versus one side of
  every shelf first; within the others, how many parts are fetched at once; shelves taken
  top-down or bottom-up;
- the order of individual connections varies from person to person without changing which parts
  are needed when (the connector holes in any order, left or right side first, top or bottom
  board first): the paper's observation that people who share a preference at the level of
  events still differ in the sequence of actions;
- small deviations: two adjacent connections swapped, or a part fetched one step early.

The generator is seeded, so the bundled 18 users can be made again and any number more.
"""

from __future__ import annotations

import random

from assembly_assist.method.demonstration import Demonstration

DOMINANT_ORDERS = (('C', 'F', 'S'), ('F', 'C', 'S'), ('F', 'S', 'C'))
ORDER_WEIGHTS = (0.4, 0.35, 0.25)
OUTLIER_ORDERS = (
    ('C', 'S', 'F'),
    ('S', 'F', 'C'),
    ('S', 'C', 'F'),
    ('F', 'S1', 'C', 'S2'),
    ('C', 'S1', 'F', 'S2'),
)
FRAME_STYLES = ('all-first', 'board-by-board')
CONNECTOR_STYLES = ('one-by-one', 'pairs', 'all-first')
SHELF_STYLES = ('both-sides', 'one-side-first')


def connectors(style, holes):
    """(fetched tokens, primary action) chunks of inserting connectors into ``holes`` in order."""
    batch = {'one-by-one': 1, 'pairs': 2, 'all-first': 8}[style]
    return [
        (
            [f'connector{j}' for j in range(n + 1, min(n + batch, 8) + 1)]
            if n % batch == 0
            else [],
            f'c{hole}',
        )
        for n, hole in enumerate(holes)
    ]


def frame(style, top_first):
    """(fetched tokens, primary action) chunks of the frame sub-task."""
    first, second = ('top', 'bottom') if top_first else ('bottom', 'top')
    if style == 'all-first':
        fetches = [
            ['long_board_left', 'long_board_right', 'top_board', 'bottom_board'],
            [],
            [],
            [],
        ]
    else:
        fetches = [
            ['long_board_left', f'{first}_board'],
            ['long_board_right'],
            [f'{second}_board'],
            [],
        ]
    return list(zip(fetches, [f'{first}_l', f'{first}_r', f'{second}_l', f'{second}_r']))


def shelves(style, order, sides):
    """(fetched tokens, primary action) chunks of screwing the shelves in ``order``.

    ``sides`` is the order of the two sides, e.g. ('l', 'r'); screws 1 then 2 on each side.
    """
    near, far = [(s + '1', s + '2') for s in sides]
    if style == 'both-sides':
        return [
            (([f'shelf{i}'] if n == 0 else []), f'sh{i}_{screw}')
            for i in order
            for n, screw in enumerate(near + far)
        ]
    first = [
        (([f'shelf{i}'] if n == 0 else []), f'sh{i}_{screw}')
        for i in order
        for n, screw in enumerate(near)
    ]
    return first + [([], f'sh{i}_{screw}') for i in order for screw in far]


def _deviate(chunks, groups, rng, meta):
    """Apply one small deviation within a sub-task: swap two connections or fetch early."""
    kind = rng.choice(['swap', 'early'])
    inner = [k for k in range(1, len(chunks)) if groups[k] == groups[k - 1]]
    if kind == 'swap':
        quiet = [k for k in inner if not chunks[k][0] and not chunks[k - 1][0]]
        if quiet:
            k = rng.choice(quiet)
            chunks[k - 1], chunks[k] = chunks[k], chunks[k - 1]
            meta['deviation'] = f'swap {chunks[k][1]} {chunks[k - 1][1]}'
    else:
        fetching = [k for k in inner if chunks[k][0]]
        if fetching:
            k = rng.choice(fetching)
            chunks[k - 1] = (chunks[k - 1][0] + chunks[k][0], chunks[k - 1][1])
            chunks[k] = ([], chunks[k][1])
            meta['deviation'] = f'early fetch before {chunks[k - 1][1]}'


def generate_person(rng, p_outlier=0.15, p_deviation=0.3):
    """The tokens and preferences (metadata) of one synthetic person."""
    if rng.random() < p_outlier:
        order = rng.choice(OUTLIER_ORDERS)
    else:
        order = rng.choices(DOMINANT_ORDERS, ORDER_WEIGHTS)[0]
    meta = {
        'order': ' '.join(order),
        'frame': rng.choice(FRAME_STYLES),
        'connectors': rng.choices(CONNECTOR_STYLES, (0.4, 0.3, 0.3))[0],
        'shelves': rng.choice(SHELF_STYLES),
        'direction': rng.choices(('top-down', 'bottom-up'), (0.7, 0.3))[0],
        'deviation': '',
    }
    shelf_order = [1, 2, 3, 4, 5] if meta['direction'] == 'top-down' else [5, 4, 3, 2, 1]
    holes = list(range(1, 9))
    if rng.random() < 0.5:
        rng.shuffle(holes)
    sides = rng.choice([('l', 'r'), ('r', 'l')])
    top_first = rng.random() < 0.5
    meta['primary_order'] = (
        f'holes {"".join(map(str, holes))} sides {"".join(sides)} '
        f'{"top" if top_first else "bottom"} first'
    )
    parts = {
        'C': connectors(meta['connectors'], holes),
        'F': frame(meta['frame'], top_first),
        'S': shelves(meta['shelves'], shelf_order, sides),
        'S1': shelves(meta['shelves'], shelf_order[:2], sides),
        'S2': shelves(meta['shelves'], shelf_order[2:], sides),
    }
    chunks, groups = [], []
    for sub_task in order:
        chunks += parts[sub_task]
        groups += [sub_task] * len(parts[sub_task])
    if rng.random() < p_deviation:
        _deviate(chunks, groups, rng, meta)
    tokens = tuple(token for fetched, primary in chunks for token in fetched + [primary])
    return tokens, meta


def generate_users(count, seed=0, **kwargs):
    """``count`` synthetic bookcase demonstrations, one per user, from a seeded generator."""
    rng = random.Random(seed)
    demos = []
    for number in range(1, count + 1):
        tokens, meta = generate_person(rng, **kwargs)
        demos.append(
            Demonstration(f'b{number:05d}', tokens, meta, f'bookcase generator seed {seed}')
        )
    return demos
