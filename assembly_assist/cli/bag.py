"""``assembly_assist bag recover BAG [BAG ...]``: complete the bags a killed recorder left.

Each BAG (a bag directory or an MCAP file) is recovered with
``assembly_assist.io.bags.recover_bag``: one line per bag, on stdout what was done, on stderr
``assembly_assist bag: error: ...`` for a bag that cannot be read or written; the exit code is
1 when any bag failed.
"""
from __future__ import annotations

import sys

from assembly_assist.io.bags import BagError, recover_bag


def run(args):
    """Entry point of ``assembly_assist bag recover``; returns the exit code."""
    status = 0
    for bag in args.bags:
        try:
            print(recover_bag(bag), flush=True)
        except BagError as error:
            print(f'assembly_assist bag: error: {error}', file=sys.stderr, flush=True)
            status = 1
    return status
