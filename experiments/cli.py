"""The ``rehab`` command line (twin: ``python -m experiments``).

Subcommands:
    demo        a short simulated rehabilitation movement -> results/demo_movement.*
    table2      band stiffness identification (LS, RLS, FFRLS) -> results/table2.csv
    reproduce   every experiment of the paper reproduction -> results/
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path


def _demo(args: argparse.Namespace) -> None:
    from experiments import demo

    demo.run(Path(args.out), seed=args.seed)


def _table2(args: argparse.Namespace) -> None:
    from experiments import table2

    table2.run(Path(args.out), seeds=args.seeds or 10, base_seed=args.seed)


EXPERIMENTS: dict[str, Callable[[argparse.Namespace], None]] = {"demo": _demo, "table2": _table2}
HELP = {
    "demo": "a short simulated movement",
    "table2": "band stiffness identification: the paper's Table 2 and beyond",
    "reproduce": "the whole paper reproduction",
}


def _reproduce(args: argparse.Namespace) -> None:
    for name, fn in EXPERIMENTS.items():
        print(f"== {name}", flush=True)
        fn(args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rehab", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for name, fn in [*EXPERIMENTS.items(), ("reproduce", _reproduce)]:
        p = sub.add_parser(name, help=HELP[name])
        p.add_argument("--out", default="results", help="output directory (default: results)")
        p.add_argument("--seed", type=int, default=0, help="base random seed (default: 0)")
        p.add_argument("--seeds", type=int, default=None, help="number of seeds (default: per experiment)")
        p.set_defaults(func=fn)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        args.func(args)
    except ValueError as exc:  # bad input: a clear message, no traceback
        print(f"rehab: error: {exc}", file=sys.stderr)
        return 2
    return 0
