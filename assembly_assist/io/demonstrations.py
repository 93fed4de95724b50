"""Demonstration files: CSV, the shelf-game CSV of the paper's online study, rosbag2 bags.

Every token must be declared by the task; errors name file, line and token
(``assembly_assist.method.demonstration``).
"""
from __future__ import annotations

import csv
import re
from pathlib import Path

from assembly_assist.io.session_bags import read_session_bags
from assembly_assist.method.demonstration import DemoError, Demonstration, check_demonstration


def _split_tokens(text):
    return tuple(t for t in re.split(r'[\s,]+', text.strip()) if t)


def read_csv(path, task):
    """Demonstrations of a CSV file with a header containing ``user`` and ``actions``.

    Actions are tokens separated by spaces; other columns are kept as metadata.
    """
    path = Path(path)
    try:
        with path.open(newline='') as stream:
            reader = csv.DictReader(stream)
            header = [h.strip() for h in (reader.fieldnames or [])]
            if 'user' not in header or 'actions' not in header:
                raise DemoError(f'{path}:1: header must contain "user" and "actions" '
                                f'(found {header})')
            reader.fieldnames = header
            demos = []
            for row in reader:
                line = reader.line_num
                if None in row:
                    raise DemoError(f'{path}:{line}: more fields than the header')
                user = (row['user'] or '').strip()
                if not user:
                    raise DemoError(f'{path}:{line}: empty user')
                meta = {k: v for k, v in row.items() if k not in ('user', 'actions')}
                demo = Demonstration(user, _split_tokens(row['actions'] or ''), meta,
                                     f'{path}:{line}')
                demos.append(check_demonstration(demo, task))
    except OSError as error:
        raise DemoError(f'{path}: cannot read ({error.strerror})') from None
    except (csv.Error, UnicodeDecodeError) as error:
        raise DemoError(f'{path}: not a valid CSV file ({error})') from None
    if not demos:
        raise DemoError(f'{path}: no demonstrations')
    return demos


def select_rounds(rows, rounds):
    """Pick the rounds that count as each user's demonstration in the shelf-game data.

    ``rounds`` is 'fastest-5-7' (the fastest of rounds 5 to 7, after the users have learned the
    game: one demonstration per user, the usual choice), 'all', or a list of round numbers.
    """
    if rounds == 'all':
        return rows
    if rounds == 'fastest-5-7':
        best = {}
        for row in rows:
            if 5 <= row['round'] <= 7:
                user = row['user']
                if user not in best or row['time'] < best[user]['time']:
                    best[user] = row
        return sorted(best.values(), key=lambda r: r['line'])
    wanted = {int(r) for r in str(rounds).split(',')}
    return [row for row in rows if row['round'] in wanted]


def read_shelf_game(path, task, rounds='fastest-5-7'):
    """Demonstrations of the shelf-game CSV of the paper's online study (Sec. VI).

    Rows are ``gameId, date, index, time, token, token, ...`` (index = round 1..7, time = the
    round's completion time in seconds); see data/shelf_game/PROVENANCE.md.
    """
    path = Path(path)
    rows = []
    try:
        lines = path.read_text().splitlines()
    except OSError as error:
        raise DemoError(f'{path}: cannot read ({error.strerror})') from None
    if not lines or not lines[0].lower().startswith('gameid'):
        raise DemoError(f'{path}:1: not a shelf-game file (header must start with gameId)')
    for number, text in enumerate(lines[1:], start=2):
        if not text.strip():
            continue
        fields = [f.strip() for f in text.split(',')]
        if len(fields) < 5:
            raise DemoError(f'{path}:{number}: expected gameId, date, index, time, actions')
        try:
            round_, time = int(fields[2]), float(fields[3])
        except ValueError:
            raise DemoError(f'{path}:{number}: index and time must be numbers '
                            f'(got {fields[2]!r}, {fields[3]!r})') from None
        rows.append({'user': fields[0], 'round': round_, 'time': time, 'line': number,
                     'date': fields[1], 'tokens': tuple(f for f in fields[4:] if f)})
    demos = []
    for row in select_rounds(rows, rounds):
        demo = Demonstration(row['user'], row['tokens'],
                             {'round': row['round'], 'time': row['time']},
                             f"{path}:{row['line']}")
        demos.append(check_demonstration(demo, task))
    if not demos:
        raise DemoError(f'{path}: no demonstrations for rounds {rounds!r}')
    return demos


def detect_format(path):
    """'bag' for rosbag2 directories and files, 'shelf-game' or 'csv' by the header."""
    path = Path(path)
    if path.is_dir() or path.suffix in ('.mcap', '.db3'):
        return 'bag'
    try:
        with path.open() as stream:
            first = stream.readline()
    except OSError as error:
        raise DemoError(f'{path}: cannot read ({error.strerror})') from None
    return 'shelf-game' if first.lower().startswith('gameid') else 'csv'


def load_demonstrations(paths, task, fmt='auto', rounds='fastest-5-7'):
    """Load demonstrations from CSV files and session bags, all checked against ``task``."""
    demos = []
    for path in paths:
        kind = detect_format(path) if fmt == 'auto' else fmt
        if kind == 'bag':
            demos.extend(check_demonstration(d, task) for d in read_session_bags(path, task))
        elif kind == 'shelf-game':
            demos.extend(read_shelf_game(path, task, rounds))
        elif kind == 'csv':
            demos.extend(read_csv(path, task))
        else:
            raise DemoError(f'unknown demonstration format {kind!r}')
    if not demos:
        raise DemoError('no demonstrations given')
    return demos


def write_csv(path, demos):
    """Write demonstrations as the CSV format (user, actions, then metadata columns)."""
    keys = sorted({k for d in demos for k in d.meta})
    with Path(path).open('w', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(['user', 'actions'] + keys)
        for demo in demos:
            writer.writerow([demo.user, ' '.join(demo.tokens)]
                            + [demo.meta.get(k, '') for k in keys])
