"""The ``rehab`` command line (twin: ``python -m experiments``).

Subcommands:
    demo                a short simulated rehabilitation movement -> results/demo_movement.*
    table2              band stiffness identification (LS, RLS, FFRLS) -> results/table2.csv
    stability           admittance stability check -> results/admittance_stability.csv
    table3              constant vs adaptive stiffness -> results/table3.csv
    participation       Fig. 12 -> results/participation*
    variable_impedance  Figs. 8-10 -> results/variable_impedance*
    sensitivity         adaptive vs constant over the person -> results/sensitivity*
    report              results/REPORT.md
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


def _stability(args: argparse.Namespace) -> None:
    from experiments import stability

    stability.run(Path(args.out), seed=args.seed)


def _table3(args: argparse.Namespace) -> None:
    from experiments import table3

    table3.run(Path(args.out), seeds=args.seeds or 10, base_seed=args.seed)


def _participation(args: argparse.Namespace) -> None:
    from experiments import paper_figures

    paper_figures.participation(Path(args.out), seed=args.seed)


def _variable_impedance(args: argparse.Namespace) -> None:
    from experiments import paper_figures

    paper_figures.variable_impedance(Path(args.out), seed=args.seed)


def _sensitivity(args: argparse.Namespace) -> None:
    from experiments import sensitivity

    sensitivity.run(Path(args.out), seed=args.seed)


def _train(args: argparse.Namespace) -> None:
    from agents.config import config_from_hyperparams
    from agents.train import train

    overrides = {"env_kwargs": {"passivity_filter": True}} if args.passivity else None
    config = config_from_hyperparams(
        args.algo, seed=args.seed, n_timesteps=args.timesteps, overrides=overrides
    )
    out = Path(args.model_dir or f"runs/{args.algo}{'_passive' if args.passivity else ''}_seed{args.seed}")
    path = train(config, out, progress_bar=True)
    print(f"saved {path}")


def _evaluate(args: argparse.Namespace) -> None:
    from experiments import compare

    print(compare.evaluate_model(Path(args.model_dir), episodes=args.seeds or 20).to_string(index=False))


def _report(args: argparse.Namespace) -> None:
    from experiments import report

    path = report.write_report(Path(args.out))
    print(f"wrote {path}")
    readme = Path(__file__).resolve().parents[1] / "README.md"
    if Path(args.out).resolve() == readme.parent / "results" and readme.exists():
        if report.update_readme(readme, Path(args.out)):
            print(f"updated the generated tables of {readme}")


EXPERIMENTS: dict[str, Callable[[argparse.Namespace], None]] = {
    "demo": _demo,
    "table2": _table2,
    "stability": _stability,
    "table3": _table3,
    "participation": _participation,
    "variable_impedance": _variable_impedance,
    "sensitivity": _sensitivity,
    "report": _report,
}
HELP = {
    "demo": "a short simulated movement",
    "table2": "band stiffness identification: the paper's Table 2 and beyond",
    "stability": "the admittance (M_r, B_r) stability check behind the defaults",
    "table3": "constant K = 100 against the adaptive law: the paper's Table 3 and Fig. 13",
    "participation": "high against low participation under the adaptive law (Fig. 12)",
    "variable_impedance": "the variable-impedance simulation of section 3.2 (Figs. 8-10)",
    "sensitivity": "where the adaptive law beats constant K = 100, over the person",
    "report": "results/REPORT.md from the tables in results/",
    "reproduce": "the whole paper reproduction (every experiment, then the report)",
}


def _reproduce(args: argparse.Namespace) -> None:
    for name, fn in EXPERIMENTS.items():
        print(f"== {name}", flush=True)
        fn(args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rehab", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train", help="train a SAC or PPO stiffness policy (stable-baselines3)")
    t.add_argument("--algo", choices=("sac", "ppo"), required=True)
    t.add_argument("--seed", type=int, default=0, help="run seed (default: 0)")
    t.add_argument("--timesteps", type=int, default=None, help="override n_timesteps of the YAML")
    t.add_argument("--passivity", action="store_true", help="train with the passivity filter on")
    t.add_argument("--model-dir", default=None, help="run directory (default: runs/<algo>_seed<seed>)")
    t.set_defaults(func=_train)
    ev = sub.add_parser("evaluate", help="evaluate a trained model on the held-out people")
    ev.add_argument("--model-dir", required=True, help="a run directory written by `rehab train`")
    ev.add_argument("--seeds", type=int, default=None, help="number of held-out people (default: 20)")
    ev.set_defaults(func=_evaluate)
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
