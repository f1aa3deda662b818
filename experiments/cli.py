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
    sessions            30-trial sessions: slacking, learning, fatigue -> results/sessions*
    probe_safety        why the old probe could destabilise, what the gated one costs -> results/probe_*
    train               train a SAC or PPO stiffness policy -> runs/<algo>_seed<seed>/
    evaluate            a policy's score card on named suites -> results/evaluate/<policy>/
    scorecard           every shipped policy's score card on every suite -> results/scorecard/
    convergence         is the card's optimum converged? twice its budget -> OUT/optimum_convergence.csv
    episode             one episode of a policy: plot (and video) -> results/episode/
    compare             learned against analytic policies -> results/compare*
    optimum             a privileged planner's optimum, every policy's regret -> results/optimum*
    safety              the safety fuzz: flagged iff a limit is crossed, probe pairs -> results/safety_fuzz*
    sweep               an evaluation or training sweep spec on a local pool or Ray -> results/sweeps/<name>/
    bench               speed against raw MuJoCo and Reacher-v5 -> results/bench*
    report              results/REPORT.md and the generated blocks of README and docs/
    reproduce           every experiment of the paper reproduction -> results/ (about 20 min on 2 cores)
    headline            the headline (make demo): Table 3, identification, a small score card, figures

Every command ends by printing its summary (units in the headers) and the files it wrote.
"""

from __future__ import annotations

import argparse
import io
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from agents.config import ALGOS
from experiments import REPO
from experiments.io import LEARNED_RTOL, RESULTS_RTOL, snapshot, table_difference, written_since

# ---------------------------------------------------------------------- the experiments
# Each returns the text of its summary; the paths written are found by main().


def _demo(args: argparse.Namespace) -> str:

    from experiments.paper import demo

    table = demo.run(Path(args.out), seed=args.seed)
    lines = []
    for name, g in table.groupby("participation", sort=False):
        err = np.hypot(g.x - g.x_desired, g.y - g.y_desired)
        force = np.hypot(g.force_x, g.force_y)
        lines.append(
            f"participation {name}: {g.time.iloc[-1]:.1f} s movement, tracking RMS "
            f"{1e3 * np.sqrt(np.mean(err**2)):.2f} mm, peak handle force {force.max():.2f} N"
        )
    return "\n".join(lines)


def _table2(args: argparse.Namespace) -> str:
    from experiments.io import console_table
    from experiments.paper import table2

    summary = table2.run(Path(args.out), seeds=10 if args.seeds is None else args.seeds, base_seed=args.seed)
    return console_table(summary, ["scenario", "estimator", "source"], ["rms_error", "convergence_time"])


def _identification(args: argparse.Namespace, choice: bool = True) -> str:
    from experiments.paper import identification

    summary = identification.run(
        Path(args.out), seeds=3 if args.seeds is None else args.seeds, base_seed=args.seed, choice=choice
    )
    by = summary.groupby("estimator", sort=False)
    table = by.agg(
        cells=("meets_goal", "size"),
        meets_goal=("meets_goal", lambda s: int(s.astype(bool).sum())),
        median_k_error_pct=("k_err_median", lambda s: 100 * s.median()),
        median_b_error_pct=("b_err_median", lambda s: 100 * s.median()),
    )
    return (
        "goal: K_hat within 20 % and B_hat within 30 % (median over the episode's last part, worse axis)\n"
        + table.to_string(float_format=lambda v: f"{v:.1f}")
    )


def _stability(args: argparse.Namespace) -> str:
    from experiments.io import console_table
    from experiments.paper import stability

    table = stability.run(Path(args.out), seed=args.seed)
    keys = ["admittance_mass", "admittance_damping", "human_stiffness", "robot_stiffness"]
    return "M_r (kg), B_r (N s/m), K_h and K_r (N/m)\n" + console_table(
        table, keys, ["force_oscillation", "mean_reward"]
    )


def _table3(args: argparse.Namespace, a2: bool = True) -> str:
    from experiments.io import console_table
    from experiments.paper import table3

    summary = table3.run(
        Path(args.out), seeds=10 if args.people is None else args.people, base_seed=args.seed, a2=a2
    )
    metrics = ["mean_reward", "max_reward", "mean_reward_power", "mean_reward_error", "tracking_rms"]
    return console_table(summary, ["policy", "source"], metrics)


def _participation(args: argparse.Namespace) -> str:
    from experiments.paper import figures as paper_figures

    table = paper_figures.participation(Path(args.out), seed=args.seed)
    agg = table.groupby(["estimator", "participation"], sort=False).agg(
        mean_robot_stiffness_n_per_m=("robot_stiffness_x", "mean"),
        mean_estimated_stiffness_n_per_m=("estimated_stiffness_x", "mean"),
        mean_reward=("reward", "mean"),
    )
    return "x axis, means over the episode\n" + agg.to_string(float_format=lambda v: f"{v:.4g}")


def _variable_impedance(args: argparse.Namespace) -> str:
    import pandas as pd

    from experiments.io import console_table
    from experiments.paper import figures as paper_figures

    summary = paper_figures.variable_impedance(Path(args.out), seed=args.seed)
    metrics = ["steady_state_max_abs_error_rad", "paper_error_bound", "max_abs_torque_nm"]
    check = pd.read_csv(Path(args.out) / "variable_impedance_check.csv")
    view = check[["admittance", "simulated_stiffness", "predicted_stiffness", "prediction_nrmse", "fits"]]
    return (
        "the paper's joint-error bound (not discriminating: met whatever the stiffness)\n"
        + console_table(summary, ["joint"], metrics)
        + "\n\nthe check that can fail: the handle's deviation from X_d against the commanded "
        "admittance's prediction (normalised RMS error; fits <= tolerance)\n"
        + view.to_string(index=False, float_format=lambda v: f"{v:.3f}")
    )


def _sensitivity(args: argparse.Namespace) -> str:
    from experiments.paper import sensitivity

    table = sensitivity.run(
        Path(args.out), seed=args.seed, seeds=sensitivity.SEEDS if args.seeds is None else args.seeds
    )
    pivot = table.pivot_table(index=["behaviour", "human_stiffness"], columns="policy", values="mean_reward")
    return "mean reward (eq. 8 per step), mean over seeds; rows: behaviour, K_h (N/m)\n" + pivot.to_string(
        float_format=lambda v: f"{v:.4g}"
    )


def _sessions(args: argparse.Namespace) -> str:
    from experiments.io import console_table
    from experiments.paper import sessions

    summary = sessions.run(Path(args.out), seed=args.seed)
    view = summary.rename(columns=lambda c: c.replace("mean_voluntary_effort", "effort"))
    metrics = ["effort_first", "effort_last", "person_work_first", "person_work_last"]
    return f"first and last {sessions.EDGE} trials (effort in N, work in J)\n" + console_table(
        view, ["person", "policy"], metrics
    )


def _compare(args: argparse.Namespace) -> str:
    from experiments.evaluation import compare
    from experiments.io import console_table

    summary = compare.run(Path(args.out), people=args.people)
    view = summary[~summary.passivity_filter.astype(bool)]
    metrics = ["mean_reward", "tracking_rms", "peak_force"]
    return "passivity filter off (the filtered rows are in the CSV)\n" + console_table(
        view, ["group", "policy", "n_people"], metrics
    )


def _optimum(args: argparse.Namespace) -> str:
    from experiments.evaluation import optimum
    from experiments.reporting.optimum import optimum_blocks

    optimum.run(Path(args.out), people=args.people)
    return optimum_blocks(Path(args.out)).get("optimum_reading", "")


def _probe_safety(args: argparse.Namespace) -> str:
    from experiments.paper import probe_safety
    from experiments.reporting.safety import probe_reading

    out = Path(args.out)
    seeds = 10 if getattr(args, "seeds", None) is None else args.seeds
    probe_safety.run(out, seeds=seeds, workers=getattr(args, "workers", None))
    return probe_reading(out)


def _safety(args: argparse.Namespace) -> str:
    from experiments.evaluation import safety

    seeds = range(args.seed, args.seed + (1 if args.seeds is None else args.seeds))
    _, totals, pairs = safety.run(Path(args.out), seeds=seeds, workers=getattr(args, "workers", None))
    return safety.summary_text(totals, pairs)


def _bench(args: argparse.Namespace) -> str:
    import contextlib
    import io

    from experiments.benchmarks import bench

    table = bench.run(Path(args.out), repeats=5 if args.repeats is None else args.repeats)
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        bench.print_table(table)
    return buffer.getvalue().rstrip()


def _report(args: argparse.Namespace) -> str:
    from experiments.reporting import report

    path = report.write_report(Path(args.out))
    readme = REPO / "README.md"
    if Path(args.out).resolve() == readme.parent / "results" and readme.exists():
        if report.update_readme(readme, Path(args.out)):
            return f"wrote {path}; updated the generated tables of {readme}"
    return f"wrote {path}"


def _train(args: argparse.Namespace) -> str:
    import dataclasses
    import json

    from agents.config import config_from_hyperparams
    from agents.train import prepare_run_folder, train

    env_kwargs: dict[str, object] = {"passivity_filter": True} if args.passivity else {}
    if args.task is not None:
        from experiments.evaluation.custom import check_task, load_task

        label, task = load_task(args.task)
        check_task(label, task)  # the arm's workspace and speed, before anything trains
        env_kwargs["task"] = task
    if args.tasks is not None:  # a training population of tasks from a file: one drawn per episode
        from experiments.evaluation.custom import read_task_list

        env_kwargs["task_distribution"] = {"tasks": read_task_list(args.tasks)}
    if args.session is not None:  # repeated trials of each drawn person (and task): the env's Session
        env_kwargs["session"] = args.session
    from rehab_env import ENV_ID, ENV_ID_V1

    config = config_from_hyperparams(
        args.algo,
        seed=args.seed,
        n_timesteps=args.timesteps,
        n_envs=args.n_envs,
        overrides={"env_kwargs": env_kwargs} if env_kwargs else None,
        path=Path(args.hyperparams) if args.hyperparams else None,
        env_id=ENV_ID_V1 if args.env == "v1" else ENV_ID,
    )
    if args.people is not None:  # a training population of people from a file, in place of the YAML's
        from experiments.evaluation.custom import load_people

        people = {"people": [profile for _, profile in load_people(args.people)]}
        kwargs = dict(config.env_kwargs)
        key = "human_distribution" if "human_distribution" in kwargs else "person_distribution"
        kwargs.pop("human_distribution", None)
        kwargs.pop("person_distribution", None)
        config = dataclasses.replace(config, env_kwargs={**kwargs, key: people})
    if args.tasks is not None and args.vec_env is None:
        config = dataclasses.replace(config, vec_env="dummy")  # a task per episode: single envs
    if args.vec_env is not None:
        config = dataclasses.replace(config, vec_env=args.vec_env)
    tags = ("_v1" if args.env == "v1" else "") + ("_passive" if args.passivity else "")
    out = Path(args.model_dir or f"runs/{args.algo}{tags}_seed{args.seed}")
    prepare_run_folder(out, args.overwrite)  # before anything is printed or trained
    print(
        f"training {args.algo.upper()} for {config.n_timesteps} steps on {config.n_envs} "
        f"{'batched arms' if config.vec_env == 'batched' else 'single envs (DummyVecEnv)'} into {out}",
        flush=True,
    )
    train(config, out, progress_bar=not args.no_progress, overwrite=args.overwrite)
    meta = json.loads((out / "config.json").read_text())
    text = f"trained in {meta['wall_seconds']:.1f} s wall ({meta['steps_per_second']:.0f} steps/s)"
    evaluations = out / "evaluations.npz"
    if evaluations.exists():
        import numpy as np

        ev = np.load(evaluations)
        returns, lengths = ev["results"][-1], ev["ep_lengths"][-1]
        text += (
            f"; last evaluation at {int(ev['timesteps'][-1])} steps: mean reward "
            f"{float((returns / lengths).mean()):.4g} (eq. 8 per step, as rehab evaluate prints it; "
            f"mean over {returns.size} evaluation episodes of {float(lengths.mean()):.0f} steps)"
        )
    return text + (
        f"\nevaluate it with: rehab evaluate {out}\n"
        "  (it plans the privileged optimum on every episode for the regret, which takes minutes; "
        "add --no-optimum to skip it)"
    )


def _evaluate(args: argparse.Namespace) -> str:
    import pandas as pd

    from experiments.evaluation import scorecard as sc
    from experiments.io import snapshot, written_since

    if args.policy and args.model_dir:
        raise ValueError(f"give POLICY ({args.policy!r}) or --model-dir ({args.model_dir!r}), not both")
    if not (args.policy or args.model_dir):
        raise ValueError(
            "rehab evaluate needs POLICY: constant:K, adaptive[:ESTIMATOR], oracle, optimum, "
            "model:RUN_DIR or a run directory (or --model-dir RUN_DIR)"
        )
    name = sc.resolve_policy(args.policy or args.model_dir)
    if isinstance(args.people, str) or args.task is not None:  # a people file or a task: custom cases
        return _evaluate_custom(args, name)
    if args.seeds is not None:
        raise ValueError(
            "--seeds is for custom cases (--people FILE.json or --task); a suite fixes its seeds"
        )
    out, cache = sc.evaluate_paths(
        name, Path(args.out) if args.out else None, Path(args.cache) if args.cache else None
    )
    before = {**snapshot(out), **snapshot(cache)}
    summary = sc.scorecard([name], args.suites or ["heldout"], args.people, out, args.workers,
                           optimum=not args.no_optimum, cache=cache,
                           rewards=args.rewards or ["eq8"])  # fmt: skip
    written = sorted(set(written_since(out, before)) | set(written_since(cache, before)))
    pairs = pd.read_csv(out / "scorecard_paired.csv")
    return "\n".join(
        [f"{name} against the paper's law (adaptive){'' if args.no_optimum else ' and the optimum'}, "
         "paired over the same episodes; mean [95 % CI] (units in the rows)", sc.summary_text(summary, pairs),
         f"wrote {len(written)} files:", *[f"  {p}" for p in written]]
    )  # fmt: skip


def _evaluate_custom(args: argparse.Namespace, name: str) -> str:
    """``rehab evaluate POLICY --people FILE.json --task FILE.json|NAME``: the policy on the
    user's people and task against the law, K_min, K_max and the optimum
    (:mod:`experiments.evaluation.custom`)."""
    from experiments.evaluation import custom
    from experiments.evaluation import scorecard as sc
    from experiments.evaluation.suites import heldout_episodes

    if args.suites:
        raise ValueError(
            f"give --suite ({' '.join(args.suites)}) or custom cases (--people FILE.json / --task), not both"
        )
    if args.rewards and list(args.rewards) != ["eq8"]:
        raise ValueError(
            f"--rewards {' '.join(args.rewards)} is for suites; custom cases are scored under the env's "
            'reward: put "reward" in the task\'s environment or score a suite (--suite NAME --rewards ...)'
        )
    if isinstance(args.people, str):
        people: Any = args.people
    else:  # --task alone: the held-out in-distribution people (the first N, default 8)
        people = [(ep.person, ep.profile) for ep in heldout_episodes(args.people or 8)]
    out = Path(args.out) if args.out else sc.DEFAULT_ROOT / sc.slug(name) / "custom"
    cache = Path(args.cache) if args.cache else out / sc.CACHE_DIR
    before = {**snapshot(out), **snapshot(cache)}
    tables = custom.run(name, people, args.task or "reach_ac", out, args.seeds or custom.DEFAULT_SEEDS,
                        args.workers, optimum=not args.no_optimum, cache=cache)  # fmt: skip
    written = sorted(set(written_since(out, before)) | set(written_since(cache, before)))
    return "\n".join([custom.summary_text(tables, name), f"wrote {len(written)} files:",
                      *[f"  {p}" for p in written]])  # fmt: skip


def _scorecard(args: argparse.Namespace) -> str:
    import pandas as pd

    from experiments.evaluation import scorecard as sc

    suites = args.suites or list(sc.suites_mod.SUITES)
    people = sc.capped_people(suites, args.people)
    summary = sc.scorecard(args.policies or list(sc.DEFAULT_POLICIES), suites, people, Path(args.out),
                           args.workers, optimum=not args.no_optimum,
                           cache=Path(args.cache) if args.cache else None,
                           rewards=args.rewards or list(sc.DEFAULT_REWARDS))  # fmt: skip
    pairs = pd.read_csv(Path(args.out) / "scorecard_paired.csv")
    return sc.summary_text(summary, pairs)


def _convergence(args: argparse.Namespace) -> str:
    from experiments.evaluation import convergence
    from experiments.evaluation import scorecard as sc

    suites = list(sc.suites_mod.SUITES)
    table = convergence.check(Path(args.out) / sc.CACHE_DIR, suites, sc.capped_people(suites, None),
                              list(sc.DEFAULT_REWARDS), args.per_suite, args.workers)  # fmt: skip
    return convergence.convergence_sentence(table)


def _episode(args: argparse.Namespace) -> str:
    from experiments.evaluation import episode
    from experiments.io import console_table

    task = None
    if args.task is not None:
        from experiments.evaluation.custom import check_task, load_task

        label, task = load_task(args.task)
        check_task(label, task)
    paths = episode.run(
        args.policy,
        args.human,
        Path(args.out),
        seed=args.seed,
        video=args.video,
        filtered=args.passivity,
        task=task,
        width=args.width,
        height=args.height,
        force_scale=args.arrow_cm_per_n / 100.0,  # cm/N -> m/N
    )
    table = episode.summary(episode.load(paths["csv"]))
    metrics = ["mean_reward", "mean_reward_power", "mean_reward_error", "tracking_rms_mm", "peak_force_N"]
    return console_table(table, ["steps", "time_s"], metrics)


def _sweep(args: argparse.Namespace) -> str:
    from experiments.sweeps import parameters as sweep
    from experiments.sweeps import training as train_sweep

    if args.target == "summarize":
        if not args.directory:
            raise ValueError("usage: rehab sweep summarize DIR (a sweep's results directory)")
        if train_sweep.is_training_sweep(Path(args.directory)):  # its spec.yaml says kind: training
            return train_sweep.summarize(Path(args.directory))
        summary = sweep.summarize(Path(args.directory), baseline=args.baseline)
        return f"{len(summary)} summary rows"
    if train_sweep.spec_kind(args.target) == train_sweep.KIND:  # training runs, not fixed policies
        return train_sweep.cli(args)
    spec = sweep.load_spec(args.target)
    out = Path(args.out or f"results/sweeps/{spec.name}")
    args.out = str(out)
    runs, todo = spec.runs(), sweep.pending(spec, out)
    if args.dry_run:
        done = {r["run_id"] for r in runs} - {r["run_id"] for r in todo}
        lines = [
            f"{r['run_id']}  {'done' if r['run_id'] in done else 'todo'}  "
            + ", ".join(f"{k}={r[k]}" for k in spec.grid)
            for r in runs
        ]
        return "\n".join([*lines, f"{len(runs)} runs, {len(todo)} to run, into {out}"])
    try:
        counts = sweep.run_sweep(
            spec,
            out,
            args.backend,
            args.workers,
            args.address,
            allow_mixed_versions=args.allow_mixed_versions,
        )
    except KeyboardInterrupt:
        left = len(sweep.pending(spec, out))
        print(f"interrupted: {len(runs) - left} of {len(runs)} runs are saved in {out}; rerun to finish")
        raise SystemExit(130) from None
    summary = sweep.summarize(out, baseline=args.baseline or spec.baseline)
    return (
        f"{counts['ok']} ran, {counts['failed']} failed, {counts['skipped']} already done; "
        f"{len(summary)} summary rows"
    )


EXPERIMENTS: dict[str, Callable[[argparse.Namespace], str]] = {
    "demo": _demo,
    "table2": _table2,
    "identification": _identification,
    "stability": _stability,
    "table3": _table3,
    "participation": _participation,
    "variable_impedance": _variable_impedance,
    "sensitivity": _sensitivity,
    "sessions": _sessions,
    "probe_safety": _probe_safety,
}


def _reproduce(args: argparse.Namespace) -> str:
    from experiments.evaluation.compare import available_learned

    steps = dict(EXPERIMENTS)
    if available_learned():  # the shipped models in agents/models
        steps["compare"] = _compare
    steps["optimum"] = _optimum  # after table3 and compare: their runs give the regret
    steps["safety"] = _safety
    steps["report"] = _report
    begin = time.perf_counter()
    _run_steps(steps, args)
    return f"the paper reproduction is in {args.out} ({time.perf_counter() - begin:.0f} s wall)"


# ---------------------------------------------------------------------- the headline
#: The headline's small score card: the shipped policies on these suites at the shipped
#: card's sizes (8 held-out people, 4 of each test group: 20 episodes), written into
#: OUT/HEADLINE_CARD; the optimum read from the shipped cache, never planned.
HEADLINE_SUITES = ("heldout", "test")
HEADLINE_CARD = "headline_scorecard"
SHIPPED_CARD = REPO / "results" / "scorecard"
#: The files whose committed copies the headline compares with what it wrote.
COMPARED = (".csv", ".png", ".md")


def _committed(out: Path) -> dict[Path, bytes]:
    """The bytes of the files under ``out`` the headline may rewrite (its committed results)."""
    if not out.is_dir():
        return {}
    files = [*out.glob("*"), *(out / HEADLINE_CARD).glob("*")]
    return {p: p.read_bytes() for p in files if p.is_file() and p.suffix in COMPARED}


def _compare_written(before: dict[Path, bytes], written: list[Path]) -> str:
    """Per file rewritten: identical bytes, within :data:`RESULTS_RTOL` (the score card's, with
    its learned rows: :data:`LEARNED_RTOL`), or different."""
    same: list[str] = []
    close: list[str] = []
    differ: list[str] = []
    new: list[str] = []
    for path in (p for p in written if p.suffix in COMPARED):
        old = before.get(path)
        if old is None:
            new.append(path.name)
        elif path.read_bytes() == old:
            same.append(path.name)
        elif path.suffix == ".csv":
            d = table_difference(pd.read_csv(path), pd.read_csv(io.BytesIO(old)))
            rtol = LEARNED_RTOL if path.parent.name == HEADLINE_CARD else RESULTS_RTOL  # learned rows
            (close if d <= rtol else differ).append(f"{path.name} ({d:.1e} of a column)")
        else:
            differ.append(path.name)
    lines = [f"{len(same)} files are the committed ones bit for bit"]
    if close:
        lines.append(f"{len(close)} agree within the tolerance across CPUs: {', '.join(close)}")
    if differ:
        lines.append(f"{len(differ)} differ from the committed ones: {', '.join(differ)}")
    if new:
        lines.append(f"{len(new)} had no earlier copy here: {', '.join(new)}")
    return "\n".join(lines)


def card_difference(fresh: pd.DataFrame, shipped: pd.DataFrame) -> dict[str, float]:
    """A score card's rows against the shipped card's rows of the same suite, episode and
    policy: :func:`table_difference` of the metrics and the regret, for the analytic policies
    with the optimum (``analytic``) and for the learned ones (``learned``); ``inf`` when an
    episode is missing from the shipped card."""
    from experiments.evaluation.compare import METRICS

    key = ["suite", "unit", "policy"]
    cols = [c for c in (*METRICS, "regret") if c in fresh.columns]
    both = fresh[key + cols].merge(shipped[key + cols], on=key, how="left", suffixes=("", "_shipped"))
    learned = both.policy.str.startswith("model:").to_numpy()
    out = {}
    for name, mask in (("analytic", ~learned), ("learned", learned)):
        part = both[mask].reset_index(drop=True)
        shipped_part = part[[f"{c}_shipped" for c in cols]].set_axis(cols, axis=1)
        out[name] = table_difference(part[cols], shipped_part) if mask.any() else 0.0
    return out


def _headline_scorecard(args: argparse.Namespace) -> str:
    """The small score card into OUT/HEADLINE_CARD, its optimum from the shipped cache, its rows
    checked against the shipped card's."""

    from experiments.evaluation import scorecard as sc
    from experiments.evaluation.compare import available_learned

    cache_dir = SHIPPED_CARD / sc.CACHE_DIR
    policies = [p for p in sc.DEFAULT_POLICIES if not p.startswith("model:")]
    if available_learned():  # the shipped models (and the rl extra)
        policies = list(sc.DEFAULT_POLICIES)
    people = {s: sc.SCORECARD_PEOPLE[s] for s in HEADLINE_SUITES}
    cache, settings = sc.OptimumCache(cache_dir), sc.card_settings()
    eps = sc.suite_episodes(HEADLINE_SUITES, people, sc.DEFAULT_REWARDS)
    missing = [f"{ep.suite}/{ep.unit}" for ep in eps if cache.get(sc.cache_key(ep, settings)) is None]
    if missing:
        raise ValueError(
            f"the shipped optimum cache {cache_dir} lacks {len(missing)} of the headline's episodes "
            f"(first: {missing[0]}); restore it (git checkout results/scorecard) or run `rehab scorecard`"
        )
    out = Path(args.out) / HEADLINE_CARD
    summary = sc.scorecard(
        policies, HEADLINE_SUITES, people, out, cache=cache_dir, rewards=sc.DEFAULT_REWARDS
    )
    text = sc.summary_text(summary, pd.read_csv(out / "scorecard_paired.csv"))
    runs = pd.read_csv(out / "scorecard_runs.csv")
    shipped = SHIPPED_CARD / "scorecard_runs.csv"
    if not shipped.exists():
        return text
    d = card_difference(runs, pd.read_csv(shipped))
    verdict = {
        name: ("bit for bit" if d[name] == 0 else f"within {rtol:g}" if d[name] <= rtol else "DIFFERENT")
        + f" (largest difference {d[name]:.1e} of a column)"
        for name, rtol in (("analytic", RESULTS_RTOL), ("learned", LEARNED_RTOL))
    }
    return (
        f"{text}\nthese {len(runs)} rows against the shipped card's ({shipped}): analytic policies and "
        f"the optimum {verdict['analytic']}; learned policies {verdict['learned']}"
    )


def _figures(args: argparse.Namespace) -> str:
    """The paper's quick figures: the demo movement, Fig. 12 and Figs. 8-10."""
    return "\n".join(fn(args) for fn in (_demo, _participation, _variable_impedance))


def version_warning(table: Path) -> str | None:
    """A line naming the packages whose version differs from those ``table`` was made with
    (its ``.meta.json``): beyond the tolerance across CPUs, a rerun is not bit for bit."""
    from experiments.io import read_meta, versions

    made, now = read_meta(table).get("versions", {}), versions()
    changed = [f"{k} {made[k]} (now {now[k]})" for k in made if k in now and made[k] != now[k]]
    if not changed:
        return None
    return (
        f"note: {table.name} was made with {', '.join(changed)}; expect differences beyond the "
        "tolerance across CPUs (install the versions of constraints.txt)"
    )


def _headline(args: argparse.Namespace) -> str:
    out = Path(args.out)
    warning = version_warning(out / "table3_runs.csv")
    if warning:
        print(warning, flush=True)
    before = _committed(out)
    start = snapshot(out)
    steps: dict[str, Callable[[argparse.Namespace], str]] = {
        "table3 (with its variants and paired reading; no a2 sweep)": lambda a: _table3(a, a2=False),
        "identification (the grid behind the headline; no probe choice)": lambda a: _identification(
            a, choice=False
        ),
        "figures (demo movement, Fig. 12, Figs. 8-10)": _figures,
        f"a small score card ({', '.join(HEADLINE_SUITES)}; the optimum from the shipped cache)": (
            _headline_scorecard
        ),
        "report": _report,
    }
    _run_steps(steps, args)
    return f"{_compare_written(before, written_since(out, start))}\nthe headline is in {out}"


def _run_steps(steps: dict[str, Callable[[argparse.Namespace], str]], args: argparse.Namespace) -> None:
    """Run each step at its default size, printing its summary and its wall time."""
    for name, fn in steps.items():
        print(f"== {name}", flush=True)
        for attr in ("seeds", "people"):  # every step at its own default count
            setattr(args, attr, None)
        begin = time.perf_counter()
        print(fn(args), flush=True)
        print(f"== {name.split(' (')[0]}: {time.perf_counter() - begin:.0f} s wall", flush=True)


# ---------------------------------------------------------------------- the parser


def count_or_file(text: str) -> int | str:
    """argparse type of ``--people``: a count (:func:`positive_int`) or the path of a JSON file."""
    try:
        return positive_int(text)
    except argparse.ArgumentTypeError:
        if text.endswith(".json") or Path(text).exists():
            return text
        raise argparse.ArgumentTypeError(
            f"{text!r} is neither a count >= 1 nor a JSON file of people; give N or FILE.json"
        ) from None


def positive_int(text: str) -> int:
    """argparse type of a count: a whole number >= 1, also written as an integral float
    (``1e5``, ``2000.0``, as the YAMLs write step counts); a clear error otherwise."""
    try:
        number = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number; give a count >= 1") from None
    if not number.is_integer():
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number; give a count >= 1")
    value = int(number)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} is not a count; give a whole number >= 1")
    return value


#: name -> (function, one-line help, description)
COMMANDS: dict[str, tuple[Callable[[argparse.Namespace], str], str, str]] = {
    "demo": (
        _demo,
        "a short simulated movement (position control) of two people",
        "Simulates the paper's A->C movement under the robot's position chain for a high- and a "
        "low-participation person; writes demo_movement.csv/png and deflection_compensation.csv.",
    ),
    "table2": (
        _table2,
        "band stiffness identification: the paper's Table 2 and beyond",
        "LS, RLS, FFRLS and variants identify an elastic band's stiffness (50 N/m) under position "
        "control (section 3.1), plus step, ramp, hold and closed-loop scenarios; writes table2.csv "
        "(errors in N/m, times in s) beside the paper's numbers, identification_runs.csv and figures.",
    ),
    "identification": (
        _identification,
        "closed-loop identification: every estimator on people of known impedance",
        "Every estimator (LS ... closed_loop) under admittance control on people of known "
        "stiffness and damping; writes closed_loop_identification.csv, its summary, the probe "
        "choice and a figure.",
    ),
    "probe_safety": (
        _probe_safety,
        "the identification probe's safety: the old probe against the gated one",
        "The sidestepping person of issue 22 at K_r = 10 N/m (10 seeds, monitor off, every control "
        "step read: peak force (N), speed (m/s), the shoulder's torque saturation) with the probe "
        "before the fix, the gated probe and none, and the probe's cost in eq. 8's reward and its "
        "identification error on the gallery and 10 held-out people; writes probe_safety.csv and "
        "probe_cost.csv.",
    ),
    "stability": (
        _stability,
        "the admittance (M_r, B_r) stability check behind the defaults",
        "Force oscillation and reward of the coupled robot and person over admittance settings; "
        "writes admittance_stability.csv.",
    ),
    "table3": (
        _table3,
        "constant K = 100 against the adaptive law: the paper's Table 3 and Fig. 13",
        "Constant robot stiffness (100 N/m) against the paper's adaptive law (and variants, and the "
        "oracle) on people drawn one per seed; writes table3.csv (eq. 8 per step, beside the paper's "
        "numbers), table3_runs.csv and table3_fig13.png.",
    ),
    "participation": (
        _participation,
        "high against low participation under the adaptive law (Fig. 12)",
        "The adaptive law's stiffness for a high- and a low-participation person (Fig. 12); writes "
        "participation.csv and participation_fig12.png.",
    ),
    "variable_impedance": (
        _variable_impedance,
        "the variable-impedance simulation of section 3.2 (Figs. 8-10)",
        "Eq. 17's time-varying impedance under eq. 18's load; writes variable_impedance.csv (joint "
        "errors in rad against the paper's bound), its series and the figure.",
    ),
    "sensitivity": (
        _sensitivity,
        "where the adaptive law beats constant K = 100, over the person",
        "The adaptive law against constant stiffness over person behaviours and stiffnesses; writes "
        "sensitivity.csv and sensitivity_map.png.",
    ),
    "sessions": (
        _sessions,
        "sessions of 30 trials: slacking, learning and fatigue under K_max, K_min and the law",
        "Three gallery people who adapt across trials (slacker, learner, fatigues) each do a "
        "session of 30 trials under constant K_max, constant K_min and the paper's law, their "
        "adaptive state carried over; writes sessions.csv (per trial: effort in N, work in J, the "
        "person's share of the work, reward), sessions_summary.csv and sessions.png.",
    ),
    "train": (
        _train,
        "train a SAC or PPO stiffness policy (stable-baselines3)",
        "Trains with the hyperparameters of agents/hyperparams/<algo>.yml (rl_zoo3 layout; or "
        "--hyperparams FILE.yml) on BatchedRehabArm (N arms stepped as one batch; the same numbers as "
        "N single envs), people drawn from the training distribution, on the YAML's task or --task; "
        "writes model.zip, vecnormalize.pkl, config.json, "
        "train.monitor.csv, evaluations.npz and TensorBoard logs into the run directory.",
    ),
    "evaluate": (
        _evaluate,
        "a policy's score card on named suites, paired against the paper's law and the optimum",
        "Runs POLICY (constant:K, adaptive[:ESTIMATOR], oracle, optimum, model:RUN_DIR, or a bare run "
        "directory of `rehab train` or an rl_zoo3 output folder) on every episode of the suites "
        "(experiments/evaluation/suites.py: heldout, ood, gallery, centre_out, circle, test), with the "
        "paper's law and the optimum (a privileged planner, cached in optimum_cache/) on the same "
        "episodes; prints each metric's mean and 95 % CI beside the law's and the optimum's, the paired "
        "difference to the law and the regret (units in the rows), and writes scorecard_runs.csv, "
        "scorecard.csv, scorecard_paired.csv, scorecard.md and scorecard.png into --out. With "
        "--people FILE.json and/or --task NAME|FILE.json it scores your own cases instead: every "
        "person x --seeds seeds on the task, the policy against the law, constant K_min and K_max and "
        "the optimum, paired per person (seeds averaged; experiments/evaluation/custom.py).",
    ),
    "scorecard": (
        _scorecard,
        "the shipped comparison: every policy's score card on every suite",
        "Runs constant:100, adaptive, oracle, the shipped SAC, PPO and SAC-with-filter models and the "
        "optimum (or --policies) on every suite (or --suites) at modest sizes, paired over the same "
        "episodes; writes scorecard_runs.csv, scorecard.csv, scorecard_paired.csv, scorecard.md and "
        "scorecard.png into --out. The defaults (59 episodes per reward, both rewards) take about "
        "3200 s of CPU with an empty optimum cache (the planner is 90 % of it): about 25 min on 2 free "
        "cores; with the shipped cache a few minutes.",
    ),
    "convergence": (
        _convergence,
        "is the score card's optimum converged? the planner again at twice its budget",
        "Plans the optimum again at twice the score card's budget (twice the CEM iterations, restarts "
        "and refinement rounds) on the first --per-suite cached episodes of every suite under both "
        "rewards, and sets the change against the paper's law's regret on the same episode "
        "(--out/scorecard_runs.csv); writes optimum_convergence.csv into --out (issue 24's goal: every "
        "change under 1 % of the law's regret). The doubled plans are cached beside the card's (a second "
        "check plans nothing); each costs about twice a card's plan (their wall seconds are in the table).",
    ),
    "episode": (
        _episode,
        "one episode of a policy: a plot of K_r, K_hat_h, force, error, reward terms (and a video)",
        "Runs one episode of POLICY (constant:K, adaptive[:ESTIMATOR], adaptive_kmax[:ESTIMATOR], "
        "oracle, model:RUN_DIR) on one person and writes episode.png (stiffness in N/m, handle force "
        "in N, tracking error in mm and eq. 8's two reward terms over time in s), episode.csv (one row "
        "per step, SI units listed in episode.meta.json) and, with --video, episode.mp4 of the arm at "
        "real speed (one frame per action period) with the person's force on the handle as an arrow.",
    ),
    "compare": (
        _compare,
        "learned against analytic policies on the held-out people (needs agents/models)",
        "Every policy (constant grid, adaptive law, oracle, the shipped SAC/PPO models) on every "
        "held-out person, passivity filter off and on; writes compare_runs.csv, compare.csv and "
        "compare.png.",
    ),
    "sweep": (
        _sweep,
        "run a sweep spec (YAML): evaluations or training runs; or `rehab sweep summarize DIR`",
        "Runs every cell of a sweep spec on a local process pool or a Ray cluster, resuming what "
        "is done; writes one Parquet/CSV row per run and a summary into the sweep's directory. A spec "
        "with `kind: training` trains a run per cell (algorithm x seed x settings), evaluates it "
        "paired against the paper's law on the held-out people, and summarizes the seeds with "
        "RL-grade statistics (IQM, optimality gap, probability of improvement; experiments.sweeps.rl_stats).",
    ),
    "optimum": (
        _optimum,
        "the optimum: a privileged planner over K_r schedules, and every policy's regret",
        "Searches each person's stiffness schedule through the simulator (the cross-entropy method on "
        "batched arms sharing the person and the noise; never worse than the constant grid, the law or "
        "the oracle) for Table 3's people and the held-out people; writes optimum_runs.csv, "
        "optimum_schedules.csv, regret.csv (optimum minus each policy's reward, eq. 8 per step), "
        "regret_runs.csv and optimum.png. Run after table3 and compare.",
    ),
    "safety": (
        _safety,
        "the safety fuzz: does the monitor flag every episode that crosses a limit?",
        "Runs about 1000 episodes (the gallery, sampled and targeted people x 3 tasks x constant "
        "K_r = 10, 100, 400 N/m and the paper's law x the FFRLS and closed_loop estimators x the "
        "probe on and off as twins) twice: monitored at 10 Hz, and unmonitored at the control rate "
        "(100 Hz) reading the plant's force (N), speed (m/s) and radius (m) every control step. "
        "Checks flagged iff crossed (same limit and time) on every episode and lists the probe "
        "pairs whose probe-on twin crosses a limit the probe-off twin does not; writes "
        "safety_fuzz.csv, safety_fuzz_summary.csv and safety_fuzz_probe_pairs.csv.",
    ),
    "bench": (
        _bench,
        "speed: RehabArm-v0 against raw MuJoCo and Reacher-v5",
        "Steps per second and simulated seconds per wall second of the env against raw MuJoCo "
        "physics and Gymnasium's Reacher-v5, batched arms and training throughput; writes bench.csv "
        "and bench_breakdown.csv. Run it on an otherwise idle machine.",
    ),
    "report": (
        _report,
        "results/REPORT.md (and the generated blocks of README and docs/) from the tables in results/",
        "Regenerates results/REPORT.md from the result tables; with --out results also README's "
        "generated blocks.",
    ),
    "reproduce": (
        _reproduce,
        "the whole paper reproduction (every experiment, then the report)",
        "Runs every experiment of the paper reproduction at its default size into --out, then "
        "compare (if the shipped models exist) and the report (`make reproduce`; measured: 19 min "
        "on the 2-core machine, 22 min of CPU). Prints each step's wall time.",
    ),
    "headline": (
        _headline,
        "the headline reproduction in minutes (`make demo`): Table 3, identification, a score card",
        "Reruns, at their default sizes, Table 3 with its variants and paired reading (not the a2 "
        "sweep) and Fig. 13 and the Pareto figure, the closed-loop identification grid behind its "
        "headline (not the probe-choice table) and its figure, the demo movement, Fig. 12 and Figs. "
        "8-10, then a small score card (the shipped policies on the heldout and test suites, its "
        "optimum read from results/scorecard/optimum_cache, never planned) into "
        "--out/headline_scorecard/, and the report. The files are those the full reproduction "
        "writes for these steps; it ends by comparing each rewritten file with the copy that was "
        "there (bit for bit, or within experiments.io.RESULTS_RTOL of its columns) and the score "
        "card's rows with the shipped card's. Measured on the 2-core machine: 2 min 6 s of wall time "
        "(3 min 6 s of CPU) alone on it, 6-7 min while other jobs ran; the identification grid and "
        "Table 3 take 80-90 % of it.",
    ),
}

OUT_HELP = "output directory (default: results)"
SEED_HELP = {
    "demo": "seed of the sensor noise (default: 0)",
    "table2": "first noise seed; run i uses seed + i (default: 0)",
    "identification": "first seed of each cell (default: 0)",
    "stability": "seed of the sensor noise (default: 0)",
    "table3": "first person's seed; person i is drawn from seed + i (default: 0)",
    "participation": "seed of the sensor noise (default: 0)",
    "variable_impedance": "seed of the sensor noise (default: 0)",
    "sensitivity": "first seed of each cell (default: 0)",
    "sessions": "seed of each session's first trial (default: 0)",
    "probe_safety": "unused: the sidestep's seeds are 0 to N - 1, the people's 0 (default: 0)",
    "compare": "unused: the held-out people are fixed data (default: 0)",
    "optimum": "unused: the people and seeds are those of table3 and compare (default: 0)",
    "safety": "first episode seed; seed i of every cell is seed + i (default: 0)",
    "bench": "unused (default: 0)",
    "report": "unused (default: 0)",
    "reproduce": "base seed of every experiment (default: 0)",
    "headline": "base seed of every experiment (default: 0; the committed results use 0)",
}


def _add_counts(name: str, p: argparse.ArgumentParser) -> None:
    if name in ("table2", "identification", "sensitivity", "probe_safety"):
        what = {
            "probe_safety": "seeds of the sidestepping person per probe (default: 10)",
            "table2": "noise seeds per scenario and estimator (default: 10)",
            "identification": "seeds per cell (behaviour x K_h x robot x estimator; default: 3)",
            "sensitivity": "seeds per cell (behaviour x K_h x policy; default: 3)",
        }[name]
        p.add_argument("--seeds", type=positive_int, default=None, metavar="N", help=what)
    if name in ("table3", "compare", "optimum"):
        what = {
            "table3": "people, one drawn per seed (default: 10)",
            "compare": "held-out people, the first N of the 30 (default: all)",
            "optimum": "at most N people of each set (default: all: 10 of Table 3, 30 held out)",
        }[name]
        p.add_argument("--people", type=positive_int, default=None, metavar="N", help=what)
    if name == "safety":
        p.add_argument(
            "--seeds",
            type=positive_int,
            default=None,
            metavar="N",
            help="episode seeds per cell (person x task x policy x estimator x probe; default: 1)",
        )
        p.add_argument(
            "--workers", type=positive_int, default=None, metavar="N", help="processes (default: all cores)"
        )
    if name == "bench":
        p.add_argument(
            "--repeats", type=positive_int, default=None, metavar="N", help="repeats per figure (default: 5)"
        )


def _add_scorecard_flags(p: argparse.ArgumentParser, out: str, suites: str, evaluate: bool) -> None:
    """The flags `rehab evaluate` and `rehab scorecard` share."""
    p.add_argument(
        "--suite",
        "--suites",
        dest="suites",
        nargs="+",
        action="extend",
        default=None,
        metavar="NAME",
        help=f"suites: heldout, ood, gallery, centre_out, circle, test (default: {suites})",
    )
    p.add_argument(
        "--people",
        type=count_or_file if evaluate else positive_int,
        default=None,
        metavar="N|FILE.json" if evaluate else "N",
        help="people per suite: the first N (of each group for ood and test; default: each suite's size); "
        "or a JSON file of your own people (a list of profile dicts, or {name: profile}), scored on "
        "--task against the law, constant K_min and K_max and the optimum, paired per person"
        if evaluate
        else "at most N people per suite (default: modest sizes, "
        "experiments.evaluation.scorecard.SCORECARD_PEOPLE)",
    )
    p.add_argument("--out", default=None if evaluate else out, help=f"output directory (default: {out})")
    p.add_argument(
        "--reward",
        "--rewards",
        dest="rewards",
        nargs="+",
        action="extend",
        default=None,
        choices=("eq8", "assist_as_needed"),
        metavar="REWARD",
        help="rewards to score under: eq8, assist_as_needed (a suite under the latter is named "
        f"SUITE@aan; default: {'eq8' if evaluate else 'both'})",
    )
    p.add_argument("--no-optimum", action="store_true", help="no optimum planner: no regret (faster)")
    p.add_argument(
        "--workers", type=positive_int, default=None, metavar="N", help="processes (default: all cores)"
    )
    p.add_argument(
        "--cache",
        default=None,
        metavar="DIR",
        help="the optimum's cache (default: OUT/optimum_cache; results/evaluate/optimum_cache for "
        "evaluate without --out)",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rehab",
        description=(
            "Zhang et al. 2024's adaptive impedance control in MuJoCo: reproduce the paper's tables "
            "and figures into results/, train and evaluate stiffness policies, run sweeps."
        ),
        epilog="`rehab COMMAND --help` describes each command.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def add(name: str) -> argparse.ArgumentParser:
        fn, help_, description = COMMANDS[name]
        p = sub.add_parser(name, help=help_, description=description)
        p.set_defaults(func=fn)
        return p

    t = add("train")
    t.add_argument("--algo", choices=ALGOS, required=True, help="the stable-baselines3 algorithm: sac or ppo")
    t.add_argument(
        "--seed", type=int, default=0, help="run seed: arm i's people come from seed + i (default: 0)"
    )
    t.add_argument(
        "--timesteps",
        type=positive_int,
        default=None,
        metavar="N",
        help="environment steps in total, all arms together (default: the YAML's n_timesteps)",
    )
    t.add_argument(
        "--n-envs",
        type=positive_int,
        default=None,
        metavar="N",
        help="training arms stepped together (default: the YAML's n_envs)",
    )
    t.add_argument(
        "--vec-env",
        choices=("batched", "dummy"),
        default=None,
        help="batched: BatchedRehabArm (compiled); dummy: SB3 DummyVecEnv (same numbers, slower); "
        "default: batched, or dummy where the env draws a task per episode (RehabArm-v1)",
    )
    t.add_argument(
        "--people",
        default=None,
        metavar="FILE.json",
        help="train on your own people (the JSON form rehab evaluate --people reads), one drawn per "
        "episode, in place of the YAML's distribution",
    )
    t.add_argument(
        "--tasks",
        default=None,
        metavar="FILE.json",
        help="train on your own tasks: a JSON list of presets or task dicts, one drawn per episode "
        "(single envs: the batched arms share one plan)",
    )
    t.add_argument(
        "--env",
        choices=("v0", "v1"),
        default="v0",
        help="the YAML entry to train with: v0 (rehab_env/RehabArm-v0, the published models) or v1 "
        "(rehab_env/RehabArm-v1: a person and a task drawn per episode, a relative observation)",
    )
    t.add_argument(
        "--session",
        type=positive_int,
        default=None,
        metavar="N",
        help="train in sessions of N trials of each person (v1: and each task) drawn at a session's "
        "start, the person's learning, slack and fatigue carried from trial to trial",
    )
    t.add_argument("--passivity", action="store_true", help="train with the passivity filter on")
    t.add_argument(
        "--hyperparams",
        default=None,
        metavar="FILE.yml",
        help="a hyperparameter YAML in rl_zoo3's layout, with an entry for the env id as the shipped "
        "ones (default: the package's agents/hyperparams/<algo>.yml)",
    )
    t.add_argument(
        "--task",
        default=None,
        metavar="NAME|FILE.json",
        help="train on this task: a preset or a JSON file of a task dict (default: the YAML's, reach_ac)",
    )
    t.add_argument("--model-dir", default=None, help="run directory (default: runs/<algo>_seed<seed>)")
    t.add_argument(
        "--overwrite",
        action="store_true",
        help="clear an earlier run in the run directory first (default: refuse a non-empty one)",
    )
    t.add_argument("--no-progress", action="store_true", help="no progress bar")

    ev = add("evaluate")
    ev.add_argument(
        "policy",
        nargs="?",
        default=None,
        help="constant:K (N/m), adaptive[:ESTIMATOR], oracle, optimum, model:RUN_DIR, or a run "
        "directory of `rehab train` / an rl_zoo3 output folder (logs/<algo>/<env>_<n>)",
    )
    ev.add_argument(
        "--model-dir",
        default=None,
        help="the same as POLICY = this run directory (kept for older scripts)",
    )
    _add_scorecard_flags(ev, "results/evaluate/<policy>", "heldout", evaluate=True)
    ev.add_argument(
        "--task",
        default=None,
        metavar="NAME|FILE.json",
        help="custom cases on this task: a preset (reach_ac, circle, centre_out_0, ...) or a JSON file "
        'of a task dict (waypoints, {"kind": "circle", ...} or {"kind": "path", "points": [[x, y], ...], '
        '"duration": s}); people: --people FILE.json, else the first --people N (default 8) held-out '
        "people; writes custom_runs.csv, custom_people.csv, custom_summary.csv, custom_paired.csv "
        "(default --out results/evaluate/<policy>/custom)",
    )
    ev.add_argument(
        "--seeds",
        type=positive_int,
        default=None,
        metavar="N",
        help="custom cases: episode seeds 0 ... N-1 per person (default: 3)",
    )

    sc = add("scorecard")
    sc.add_argument(
        "--policies",
        nargs="+",
        default=None,
        metavar="POLICY",
        help="policies as for `rehab evaluate` (default: constant:100 adaptive oracle "
        "model:agents/models/sac model:agents/models/ppo model:agents/models/sac_passive optimum)",
    )
    _add_scorecard_flags(sc, "results/scorecard", "all of them", evaluate=False)

    cv = add("convergence")
    cv.add_argument(
        "--out", default="results/scorecard", help="the score card's directory (default: results/scorecard)"
    )
    cv.add_argument(
        "--per-suite",
        type=positive_int,
        default=1,
        metavar="N",
        help="cached episodes checked per suite and reward: the first N (default: 1; each costs "
        "about twice a card's plan)",
    )
    cv.add_argument(
        "--workers", type=positive_int, default=None, metavar="N", help="processes (default: all cores)"
    )

    ep = add("episode")
    ep.add_argument(
        "policy",
        help="constant:K (K in N/m), adaptive[:ESTIMATOR], adaptive_kmax[:ESTIMATOR], oracle, model:RUN_DIR",
    )
    ep.add_argument(
        "--human",
        default=None,
        metavar="PERSON",
        help=(
            "the person: a gallery name (experiments/data/people_gallery.json: healthy, spastic, "
            "slacker, ...), "
            "a held-out id (in_distribution-00 ... -29, ood_low_participation-00 ... -09, "
            "ood_fast_fatigue-.., ood_effort_drop-..), its index 0-59 in "
            "experiments/data/heldout_humans.json, "
            "participation:P (P in [0, 1]), or a JSON file of a profile dict "
            "(default: the environment's default person, participation 1.0)"
        ),
    )
    ep.add_argument(
        "--task",
        default=None,
        metavar="NAME|FILE.json",
        help="the task: a preset (reach_ac, circle, centre_out_0, ...) or a JSON file of a task dict "
        "(waypoints, circle or path; default: reach_ac, or a model's training task)",
    )
    ep.add_argument("--out", default="results/episode", help="output directory (default: results/episode)")
    ep.add_argument(
        "--seed",
        type=int,
        default=0,
        help="episode seed: sensor noise, random schedules, policy (default: 0)",
    )
    ep.add_argument(
        "--video",
        action="store_true",
        help="also write episode.mp4 at real speed (1 frame per action period, 10 frames/s by default; "
        "needs imageio-ffmpeg and MUJOCO_GL=egl when headless)",
    )
    ep.add_argument("--passivity", action="store_true", help="with the passivity filter on K_r")
    ep.add_argument("--width", type=int, default=480, help="video width (px, even, 16-640; default: 480)")
    ep.add_argument("--height", type=int, default=480, help="video height (px, even, 16-640; default: 480)")
    ep.add_argument(
        "--arrow-cm-per-n",
        type=float,
        default=5.0,
        metavar="CM",
        help="length of the video's force arrow per newton of handle force (cm/N; default: 5)",
    )

    sw = add("sweep")
    sw.add_argument(
        "target",
        help="a spec file (YAML: fixed policies, or training runs with 'kind: training'), or 'summarize'",
    )
    sw.add_argument(
        "directory",
        nargs="?",
        help="with 'summarize': the sweep's results directory (a training sweep's gets RL statistics)",
    )
    sw.add_argument("--out", default=None, help="results directory (default: results/sweeps/<name>)")
    sw.add_argument("--backend", choices=("local", "ray"), default="local", help="local process pool or Ray")
    sw.add_argument("--address", default=None, help="Ray cluster address (ray.init(address=...))")
    sw.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        metavar="N",
        help="local processes / Ray CPUs, one run each (default: REHAB_WORKERS or all cores)",
    )
    sw.add_argument("--dry-run", action="store_true", help="list the runs and what is done; run nothing")
    sw.add_argument(
        "--allow-mixed-versions", action="store_true", help="add runs to a folder of another code version"
    )
    sw.add_argument(
        "--baseline",
        default=None,
        metavar="POLICY",
        help="the policy the others meet paired in summary_paired.csv (default: the spec's "
        "baseline, else constant:100 if the sweep ran it, else its first policy)",
    )

    for name in [*EXPERIMENTS, "compare", "optimum", "safety", "bench", "report", "reproduce", "headline"]:
        p = add(name)
        p.add_argument(
            "--out",
            default="results",
            help=OUT_HELP
            if name != "report"
            else ("results directory to read and write REPORT.md into (default: results)"),
        )
        p.add_argument("--seed", type=int, default=0, help=SEED_HELP[name])
        _add_counts(name, p)
    return parser


def _written_dir(args: argparse.Namespace) -> Path | None:
    """The directory a command writes into (for the list of files it wrote)."""
    if args.command == "train":
        return Path(
            args.model_dir or f"runs/{args.algo}{'_passive' if args.passivity else ''}_seed{args.seed}"
        )
    if args.command == "evaluate" or (args.command == "sweep" and args.dry_run):
        return None
    if args.command == "sweep" and args.target == "summarize":
        return Path(args.directory) if args.directory else None
    return Path(args.out) if getattr(args, "out", None) else None


def main(argv: list[str] | None = None) -> int:
    from experiments.io import snapshot, written_since

    args = build_parser().parse_args(argv)
    directory = _written_dir(args)
    before = snapshot(directory) if directory is not None else {}
    try:
        text = args.func(args)
    except ValueError as exc:  # bad input: a clear message, no traceback
        print(f"rehab: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C: one line (the workers ignore it; what finished is kept)
        print(f"rehab: interrupted: {args.command} stopped by Ctrl-C", file=sys.stderr)
        return 130
    if text:
        print(text)
    directory = _written_dir(args)  # a sweep's directory is known after its spec is read
    if directory is not None:
        written = written_since(directory, before)
        if written:
            print(f"wrote {len(written)} files:")
            for path in written:
                print(f"  {path}")
    return 0
