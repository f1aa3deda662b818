"""The ``rehab`` command line (twin: ``python -m experiments``).

Subcommands:
    demo                a short simulated rehabilitation movement -> results/demo_movement.*
    table2              band stiffness identification (LS, RLS, FFRLS) -> results/table2.csv
    identification      closed-loop identification -> results/closed_loop_identification*
    stability           admittance stability check -> results/admittance_stability.csv
    table3              constant vs adaptive stiffness -> results/table3.csv
    participation       Fig. 12 -> results/participation*
    variable_impedance  Figs. 8-10 -> results/variable_impedance*
    sensitivity         adaptive vs constant over the person -> results/sensitivity*
    train               train a SAC or PPO stiffness policy -> runs/<algo>_seed<seed>/
    evaluate            a trained run on the held-out people (printed)
    compare             learned against analytic policies -> results/compare*
    sweep               a sweep spec on a local pool or Ray -> results/sweeps/<name>/
    bench               speed against raw MuJoCo and Reacher-v5 -> results/bench*
    report              results/REPORT.md and README's generated tables
    reproduce           every experiment of the paper reproduction -> results/
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

from agents.config import ALGOS


def _demo(args: argparse.Namespace) -> None:
    from experiments import demo

    demo.run(Path(args.out), seed=args.seed)


def _table2(args: argparse.Namespace) -> None:
    from experiments import table2

    table2.run(Path(args.out), seeds=args.seeds or 10, base_seed=args.seed)


def _identification(args: argparse.Namespace) -> None:
    from experiments import identification

    summary = identification.run(Path(args.out), seeds=args.seeds or 3, base_seed=args.seed)
    goal = summary[summary.estimator == "closed_loop"]
    met = int(goal.meets_goal.astype(bool).sum())
    print(f"closed_loop meets the goal (K_hat within 20 %, B_hat within 30 %) in {met} of {len(goal)} cells")
    print(
        f"wrote {Path(args.out) / 'closed_loop_identification.csv'} and its summary, probe choice and figure"
    )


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


def _compare(args: argparse.Namespace) -> None:
    from experiments import compare

    compare.run(Path(args.out), people=args.seeds)


def _sweep(args: argparse.Namespace) -> None:
    from experiments import sweep

    if args.target == "summarize":
        if not args.directory:
            raise ValueError("usage: rehab sweep summarize DIR (a sweep's results directory)")
        summary = sweep.summarize(Path(args.directory))
        print(f"wrote {Path(args.directory) / 'summary.csv'} ({len(summary)} rows)")
        return
    spec = sweep.load_spec(args.target)
    out = Path(args.out or f"results/sweeps/{spec.name}")
    runs, todo = spec.runs(), sweep.pending(spec, out)
    if args.dry_run:
        done = {r["run_id"] for r in runs} - {r["run_id"] for r in todo}
        for r in runs:
            fields = ", ".join(f"{k}={r[k]}" for k in spec.grid)
            print(f"{r['run_id']}  {'done' if r['run_id'] in done else 'todo'}  {fields}")
        print(f"{len(runs)} runs, {len(todo)} to run, into {out}")
        return
    try:
        counts = sweep.run_sweep(spec, out, backend=args.backend, workers=args.workers, address=args.address)
    except KeyboardInterrupt:
        left = len(sweep.pending(spec, out))
        print(f"interrupted: {len(runs) - left} of {len(runs)} runs are saved in {out}; rerun to finish")
        raise SystemExit(130) from None
    print(
        f"{counts['ok']} ran, {counts['failed']} failed, {counts['skipped']} already done; results in {out}"
    )
    sweep.summarize(out)


def _bench(args: argparse.Namespace) -> None:
    from experiments import bench

    bench.print_table(bench.run(Path(args.out), repeats=args.seeds or 5))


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
    "identification": _identification,
    "stability": _stability,
    "table3": _table3,
    "participation": _participation,
    "variable_impedance": _variable_impedance,
    "sensitivity": _sensitivity,
}
EXTRA = {
    "compare": _compare,
    "bench": _bench,
    "report": _report,
}  # compare needs trained models: not in reproduce
HELP = {
    "demo": "a short simulated movement",
    "table2": "band stiffness identification: the paper's Table 2 and beyond",
    "identification": "closed-loop identification: every estimator on people of known impedance",
    "stability": "the admittance (M_r, B_r) stability check behind the defaults",
    "table3": "constant K = 100 against the adaptive law: the paper's Table 3 and Fig. 13",
    "participation": "high against low participation under the adaptive law (Fig. 12)",
    "variable_impedance": "the variable-impedance simulation of section 3.2 (Figs. 8-10)",
    "sensitivity": "where the adaptive law beats constant K = 100, over the person",
    "compare": "learned against analytic policies on the held-out people (needs agents/models)",
    "bench": "speed: RehabArm-v0 against raw MuJoCo and Reacher-v5 (--seeds = repeats)",
    "report": "results/REPORT.md from the tables in results/",
    "reproduce": "the whole paper reproduction (every experiment, then the report)",
}


def _reproduce(args: argparse.Namespace) -> None:
    from experiments.compare import available_learned

    steps = dict(EXPERIMENTS)
    if available_learned():  # the shipped models in agents/models
        steps["compare"] = _compare
    steps["report"] = _report
    for name, fn in steps.items():
        print(f"== {name}", flush=True)
        fn(args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rehab", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train", help="train a SAC or PPO stiffness policy (stable-baselines3)")
    t.add_argument("--algo", choices=ALGOS, required=True, help="the stable-baselines3 algorithm")
    t.add_argument("--seed", type=int, default=0, help="run seed (default: 0)")
    t.add_argument("--timesteps", type=int, default=None, help="override n_timesteps of the YAML")
    t.add_argument("--passivity", action="store_true", help="train with the passivity filter on")
    t.add_argument("--model-dir", default=None, help="run directory (default: runs/<algo>_seed<seed>)")
    t.set_defaults(func=_train)
    ev = sub.add_parser("evaluate", help="evaluate a trained model on the held-out people")
    ev.add_argument("--model-dir", required=True, help="a run directory written by `rehab train`")
    ev.add_argument("--seeds", type=int, default=None, help="number of held-out people (default: 20)")
    ev.set_defaults(func=_evaluate)
    sw = sub.add_parser("sweep", help="run a sweep spec (YAML), or `rehab sweep summarize DIR`")
    sw.add_argument("target", help="a spec file, or 'summarize'")
    sw.add_argument("directory", nargs="?", help="with 'summarize': the sweep's results directory")
    sw.add_argument("--out", default=None, help="results directory (default: results/sweeps/<name>)")
    sw.add_argument("--backend", choices=("local", "ray"), default="local", help="local process pool or Ray")
    sw.add_argument("--address", default=None, help="Ray cluster address (ray.init(address=...))")
    sw.add_argument(
        "--workers", type=int, default=None, help="local processes / Ray CPUs (default: all cores)"
    )
    sw.add_argument("--dry-run", action="store_true", help="list the runs and what is done; run nothing")
    sw.set_defaults(func=_sweep)
    for name, fn in [*EXPERIMENTS.items(), *EXTRA.items(), ("reproduce", _reproduce)]:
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
