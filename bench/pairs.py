"""The same-room pairs that the registration benches run on (``bench/answers.py``, ``bench/candidates.py``,
``bench/structure.py``): ``--data ROOT`` and ``--per-kind N``, read one way."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_pair_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data", required=True)
    parser.add_argument("--per-kind", type=int, default=None,
                        help="the first N pairs of each kind (same and across partial rooms)")


def load_pairs(args: argparse.Namespace) -> list:
    """The same-room pairs of ``args.data`` (:func:`gprcli.data.zind.find_pairs`), only the first
    ``args.per_kind`` of each kind where given; exits when there are none."""
    from gprcli.data.zind import find_pairs, first_of_each_kind, load_root

    pairs = find_pairs(load_root(Path(args.data)))
    if args.per_kind is not None:
        pairs = first_of_each_kind(pairs, args.per_kind)
    if not pairs:
        sys.exit(f"{args.data}: no pairs")
    return pairs
