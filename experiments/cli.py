"""The ``rehab`` command line (twin: ``python -m experiments``).

Subcommands:
    demo        a short simulated rehabilitation movement -> results/demo_movement.*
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


EXPERIMENTS: dict[str, Callable[[argparse.Namespace], None]] = {"demo": _demo}


def _reproduce(args: argparse.Namespace) -> None:
    for name, fn in EXPERIMENTS.items():
        print(f"== {name}", flush=True)
        fn(args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rehab", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for name, fn, help_ in [
        ("demo", _demo, "a short simulated movement"),
        ("reproduce", _reproduce, "the whole paper reproduction"),
    ]:
        p = sub.add_parser(name, help=help_)
        p.add_argument("--out", default="results", help="output directory (default: results)")
        p.add_argument("--seed", type=int, default=0, help="base random seed (default: 0)")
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
