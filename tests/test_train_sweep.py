"""Training sweeps: spec validation, rows paired with the paper's law, SIGKILL mid-training
and resume, identical rows from the local pool and Ray.

The runs are tiny (100 steps on 2 arms, one held-out person): what is tested is the
machinery (ids, atomic commits, resume, determinism), not learning.
"""

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml

from experiments.sweeps import training as train_sweep
from experiments.sweeps.engine import StaleLockWarning
from experiments.sweeps.parameters import SpecError

#: One worker under xdist: the module fixture (a training sweep) is computed once, and its
#: Ray test never runs beside another local Ray cluster.
pytestmark = pytest.mark.xdist_group("ray_and_training_sweeps")

ROOT = Path(__file__).resolve().parents[1]
TINY = {
    "algo": "sac",
    "n_envs": 2,
    "n_timesteps": 100,
    "eval_freq": 100,
    "eval_episodes": 1,
    "eval_people": 1,
    "hyperparams": {"learning_starts": 50, "batch_size": 16, "buffer_size": 500},
}
#: Columns that may differ between identical runs: time, machine, and the checkout's
#: dirty flag (other work may touch the tree while a test runs), in git_sha and code_version.
IGNORED = [*train_sweep.VOLATILE, "git_sha", "code_version"]


def write_spec(path: Path, grid: dict, fixed: dict | None = None, **top) -> Path:
    path.write_text(
        yaml.safe_dump({"name": "t", "kind": "training", "grid": grid, "fixed": fixed or {}, **top})
    )
    return path


def comparable(out: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    final, curve = train_sweep.load_runs(out)
    final = final.drop(columns=IGNORED).sort_values(["run_id", "person"]).reset_index(drop=True)
    curve = curve.sort_values(["run_id", "timesteps", "episode"]).reset_index(drop=True)
    return final, curve


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> tuple[Path, Path]:
    """The tiny two-seed spec, run without interruption on the local pool."""
    tmp = tmp_path_factory.mktemp("train_sweep")
    spec_path = write_spec(tmp / "s.yaml", {"seed": [0, 100]}, TINY)
    out = tmp / "reference"
    counts = train_sweep.run_sweep(train_sweep.load_spec(spec_path), out, workers=2, progress=False)
    assert counts == {"total": 2, "skipped": 0, "ok": 2, "failed": 0}
    return spec_path, out


@pytest.mark.parametrize(
    "grid, fixed, match",
    [
        ({"seed": [0], "colour": ["red"]}, {"algo": "sac"}, "unknown key 'colour' in grid"),
        ({"seed": [0]}, {"algo": "sac", "n_envs": "8"}, "fixed.n_envs = '8' has type str; expected int"),
        ({"seed": [0]}, {"algo": "sac", "passivity_filter": 1}, "passivity_filter = 1 has type int"),
        ({"algo": ["sac", "dqn"]}, {}, r"grid.algo = 'dqn' is unknown; the algorithms are \['sac', 'ppo'\]"),
        ({"seed": [0]}, {}, "needs 'algo'"),
        (
            {"algo": ["sac", "ppo"]},
            {"hyperparams": {"clip_range": 0.1}},
            "clip_range is not a hyperparameter of SAC",
        ),
        (
            {"algo": ["ppo"]},
            {"hyperparams": {"lerning_rate": 1e-3}},
            "lerning_rate is not a hyperparameter of PPO",
        ),
        (
            {"algo": ["ppo"]},
            {"hyperparams": {"n_envs": 4}},
            "n_envs is not a hyperparameter .* top-level keys",
        ),
        (
            {"algo": ["ppo"]},
            {"hyperparams": {"batch_size": 6.5}},
            "batch_size = 6.5 has type float; PPO expects an int",
        ),
        ({"algo": ["sac"]}, {"hyperparams": {"policy_kwargs": "[8, 8]"}}, "expects a mapping"),
        ({"algo": ["sac"]}, {"hyperparams": {"policy_kwargs": "dict(net_arch="}}, "does not evaluate"),
        ({"algo": ["sac"]}, {"hyperparams": {"train_freq": [2, "week"]}}, r"train_freq = \[2, 'week'\]"),
        ({"algo": ["sac"]}, {"human_distribution": "elderly"}, "human_distribution = 'elderly' is unknown"),
        ({"algo": ["sac"]}, {"eval_people": 31}, r"eval_people = 31 must be in \[1, 30\]"),
        ({"algo": ["sac"], "seed": []}, {}, "grid.seed must be a non-empty list"),
        ({"algo": ["sac"], "seed": [0, 1000, 0]}, {}, r"grid.seed lists seed 0 2 times"),
        ({"algo": ["sac"]}, {"seed": -1000}, r"fixed.seed = -1000 is negative"),
        ({"algo": ["sac"]}, {"algo": "ppo"}, r"\['algo'\] are in both grid and fixed"),
    ],
)
def test_invalid_training_specs_fail_before_running_naming_the_key(tmp_path, grid, fixed, match):
    spec = write_spec(tmp_path / "s.yaml", grid, fixed)
    with pytest.raises(SpecError, match=match):
        train_sweep.load_spec(spec)
    assert not (tmp_path / "runs").exists()


def test_unknown_kinds_and_top_level_keys_are_errors(tmp_path):
    with pytest.raises(SpecError, match="kind = 'evaluation' is unknown; use kind: training"):
        train_sweep.spec_kind(write_spec(tmp_path / "a.yaml", {"algo": ["sac"]}, kind="evaluation"))
    with pytest.raises(SpecError, match=r"unknown top-level key\(s\) \['baseline'\]"):
        train_sweep.load_spec(write_spec(tmp_path / "b.yaml", {"algo": ["sac"]}, baseline="sac"))
    plain = tmp_path / "c.yaml"
    plain.write_text("name: c\ngrid:\n  policy: [adaptive]\n")
    assert train_sweep.spec_kind(plain) is None  # an evaluation sweep: experiments.sweeps.parameters's


def test_yaml_1e_minus_3_is_a_number_and_2e4_steps_are_the_same_run(tmp_path):
    a = tmp_path / "a.yaml"
    a.write_text(
        "kind: training\ngrid: {seed: [0]}\n"
        "fixed: {algo: sac, n_timesteps: 2e4, hyperparams: {learning_rate: 1e-3}}\n"
    )
    b = write_spec(
        tmp_path / "b.yaml",
        {"seed": [0]},
        {"algo": "sac", "n_timesteps": 20000, "hyperparams": {"learning_rate": 0.001}},
    )
    (ra,), (rb,) = train_sweep.load_spec(a).runs(), train_sweep.load_spec(b).runs()
    assert ra["hyperparams"] == {"learning_rate": 0.001} and ra["n_timesteps"] == 20000
    assert ra["run_id"] == rb["run_id"]
    config = train_sweep.train_config(ra)
    assert config.algo_kwargs["learning_rate"] == 0.001 and config.n_envs == 8  # the YAML's arms


def test_the_shipped_study_trains_both_algorithms_at_their_yaml_budgets_with_ten_seeds(tmp_path, capsys):
    from agents.config import load_hyperparams
    from experiments import cli

    spec = train_sweep.load_spec(ROOT / "experiments" / "sweeps" / "training.yaml")
    runs = spec.runs()
    assert len(runs) == 40 and len({r["run_id"] for r in runs}) == 40
    for algo in ("sac", "ppo"):
        hp = load_hyperparams(algo)
        mine = [r for r in runs if r["algo"] == algo]
        assert {(r["n_timesteps"], r["n_envs"]) for r in mine} == {(int(hp["n_timesteps"]), hp["n_envs"])}
        # issue 24: at least 10 seeds per configuration, the run being the statistics' unit
        assert sorted({r["seed"] for r in mine}) == list(range(0, 10000, 1000))
        assert {r["eval_people"] for r in mine} == {20}
    labels = {r["config_label"] for r in runs}
    assert labels == {"sac, filter off", "sac, filter on", "ppo, filter off", "ppo, filter on"}
    out = tmp_path / "out"
    assert (
        cli.main(
            ["sweep", str(ROOT / "experiments" / "sweeps" / "training.yaml"), "--out", str(out), "--dry-run"]
        )
        == 0
    )
    assert "40 training runs, 40 to run" in capsys.readouterr().out and not out.exists()


@pytest.mark.slow  # a subprocess or Ray; tests/test_engine.py checks the contract fast
def test_sigkill_mid_training_leaves_nothing_trusted_and_resume_matches_an_uninterrupted_sweep(
    reference, tmp_path
):
    spec_path, ref_out = reference
    first, second = (r["run_id"] for r in train_sweep.load_spec(spec_path).runs())
    out = tmp_path / "out"
    runs = out / "runs"
    cmd = [sys.executable, "-m", "experiments", "sweep", str(spec_path), "--out", str(out), "--workers", "1"]
    proc = subprocess.Popen(
        cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    deadline = time.time() + 120

    def training_second() -> bool:  # the second run is in learn(): its TensorBoard folder exists
        return (runs / f"{first}.parquet").exists() and any(runs.glob(f".{second}.partial.*/tb/*"))

    while time.time() < deadline and not training_second() and proc.poll() is None:
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its worker, mid-training
    proc.wait()
    assert (runs / f"{first}.parquet").exists() and (runs / first / "model.zip").exists()
    assert not (runs / f"{second}.parquet").exists()  # no row
    assert not (runs / second).exists() and not (runs / f"{second}.curve.parquet").exists()  # no trusted dir
    assert [c["run_id"] for c in train_sweep.pending(train_sweep.load_spec(spec_path), out)] == [second]

    with pytest.warns(StaleLockWarning, match=rf"that is gone \(pid {proc.pid} on host"):  # its lock
        counts = train_sweep.run_sweep(train_sweep.load_spec(spec_path), out, workers=1, progress=False)
    assert counts == {"total": 2, "skipped": 1, "ok": 1, "failed": 0}
    assert not list(runs.glob(".*")), "partial folders and temporary files are cleaned"
    assert not (out / ".sweep.lock").exists()
    assert (runs / second / "model.zip").exists() and (runs / second / "evaluations.npz").exists()
    got, want = comparable(out), comparable(ref_out)
    pd.testing.assert_frame_equal(got[0], want[0], check_exact=True)  # metrics bit for bit
    pd.testing.assert_frame_equal(got[1], want[1], check_exact=True)


@pytest.mark.slow  # a subprocess or Ray; tests/test_engine.py checks the contract fast
def test_local_and_ray_backends_give_identical_rows(reference, tmp_path):
    ray = pytest.importorskip("ray")
    spec_path, ref_out = reference
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        counts = train_sweep.run_sweep(
            train_sweep.load_spec(spec_path), tmp_path, "ray", workers=2, progress=False
        )
    finally:
        ray.shutdown()
    assert counts["ok"] == 2
    got, want = comparable(tmp_path), comparable(ref_out)
    pd.testing.assert_frame_equal(got[0], want[0], check_exact=True)
    pd.testing.assert_frame_equal(got[1], want[1], check_exact=True)


def test_rows_are_tidy_paired_with_the_law_and_equal_rehab_evaluate(reference):
    """The schema the statistics read; the law's columns are the law on the same person and
    seed; the model's metrics are those of `rehab evaluate` (experiments.evaluation.compare)."""
    from experiments.evaluation import compare

    _, out = reference
    final, curve = train_sweep.load_runs(out)
    assert (
        tuple(final.columns) == train_sweep.final_columns()
        and tuple(curve.columns) == train_sweep.CURVE_COLUMNS
    )
    assert set(compare.METRICS) <= set(final.columns) and {f"law_{m}" for m in compare.METRICS} <= set(
        final.columns
    )
    assert (
        len(final) == 2
        and set(final.person) == {"in_distribution-00"}
        and (final.group == "in_distribution").all()
    )
    assert (
        final.config_label.unique().tolist() == ["sac, filter off"] and final.passivity_filter.dtype == bool
    )
    assert (final.wall_s >= final.train_s).all() and (final.train_s > 0).all()
    law = train_sweep.person_metrics("adaptive", {"passivity_filter": False}, train_sweep.heldout_people(1))[
        0
    ]
    assert final.law_mean_reward.tolist() == [law["mean_reward"]] * 2
    row = final.iloc[0]
    table = compare.evaluate_model(out / "runs" / row.run_id, episodes=1).set_index("metric")
    for metric in compare.METRICS:
        assert row[metric] == table.loc[metric, "mean"], metric
    # the curve: EvalCallback's evaluation at 100 steps, one episode of 100 actions
    assert curve.timesteps.unique().tolist() == [100] and (curve.episode_length == 100).all()
    assert (curve.eval_reward == curve.eval_reward_mean).all()
    assert train_sweep.is_training_sweep(out) and "sac, filter off" in train_sweep.summary_table(final).index


def test_a_run_that_raises_is_recorded_and_retried(tmp_path):
    # PPO refuses batch_size 1 when it is built: the spec is valid, the run fails
    spec = train_sweep.load_spec(
        write_spec(
            tmp_path / "s.yaml", {"seed": [0]}, {**TINY, "algo": "ppo", "hyperparams": {"batch_size": 1}}
        )
    )
    assert train_sweep.run_sweep(spec, tmp_path, workers=1, progress=False)["failed"] == 1
    final, curve = train_sweep.load_runs(tmp_path, include_failed=True)
    assert final.status.tolist() == ["failed"] and "batch_size" in final.error.iloc[0] and curve.empty
    assert not (tmp_path / "runs" / final.run_id.iloc[0]).exists()
    again = train_sweep.run_sweep(spec, tmp_path, workers=1, progress=False)
    assert again == {"total": 1, "skipped": 0, "ok": 0, "failed": 1}


def test_replicate_seeds_that_share_people_are_refused(tmp_path):
    """Seeds 0 and 1 on 8 arms share 7 training streams (arm i is seeded seed + i): the spec
    is refused, naming the seeds and a spacing that works; seeds 64 apart pass."""
    fixed = {**TINY, "n_envs": 8}
    with pytest.raises(train_sweep.SpecError, match=r"seeds 0 and 1 share 7 environment seed stream"):
        train_sweep.load_spec(write_spec(tmp_path / "a.yaml", {"seed": [0, 1]}, fixed))
    spec = train_sweep.load_spec(write_spec(tmp_path / "b.yaml", {"seed": [0, 64]}, fixed))
    a, b = (train_sweep.seed_streams(r) for r in spec.runs())
    assert not a & b and len(a) == 8 + fixed.get("eval_episodes", train_sweep.DEFAULTS["eval_episodes"])


def test_summary_reads_only_the_runs_of_the_directorys_spec(reference, tmp_path):
    """A run left in the folder by an earlier spec (another id) is not counted."""
    _, out = reference
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    final, _ = train_sweep.load_runs(copy)
    stale = final[final.run_id == final.run_id.iloc[0]].assign(run_id="0123456789abcdef")
    stale.to_parquet(copy / "runs" / "0123456789abcdef.parquet", index=False)
    again, _ = train_sweep.load_runs(copy)
    assert set(again.run_id) == set(final.run_id) and "0123456789abcdef" not in set(again.run_id)


def test_rl_zoo3_string_forms_and_integral_floats_are_the_yamls_values(tmp_path):
    """hyperparams/*.yml write policy_kwargs and normalize as strings and buffer sizes as
    1e5: a spec may too, and the run trains exactly what the mapping / int form gives."""
    as_text = {"policy_kwargs": "dict(net_arch=[8, 8])",
               "normalize": "{'norm_obs': True, 'norm_reward': False}", "buffer_size": 1e5}  # fmt: skip
    as_data = {"policy_kwargs": {"net_arch": [8, 8]}, "normalize": {"norm_obs": True, "norm_reward": False},
               "buffer_size": 100000}  # fmt: skip
    configs = []
    for name, hp in (("a", as_text), ("b", as_data)):
        spec = train_sweep.load_spec(
            write_spec(tmp_path / f"{name}.yaml", {"seed": [0]}, {**TINY, "hyperparams": hp})
        )
        configs.append(train_sweep.train_config(spec.runs()[0]))
    a, b = configs
    assert a.algo_kwargs == b.algo_kwargs and a.normalize == b.normalize
    assert a.algo_kwargs["buffer_size"] == 100000 and isinstance(a.algo_kwargs["buffer_size"], int)


def test_shipped_run_rows_read_back_exactly_and_the_statistics_need_no_run_folders(reference, tmp_path):
    """`rehab sweep summarize` ships every run's rows (runs.csv, run_curves.csv, floats exact);
    a folder with only those (a clone of results/) gives the same rows and the same statistics."""
    _, out = reference
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    train_sweep.summarize(copy)  # from the run folders: writes the statistics and the rows
    final, curve = train_sweep.load_runs(copy)
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    for name in ("spec.yaml", train_sweep.RUN_ROWS, train_sweep.RUN_CURVES):
        shutil.copy(copy / name, shipped / name)
    again, again_curve = train_sweep.load_runs(shipped)
    numeric = final.select_dtypes("number").columns
    assert len(numeric) > 20 and list(again.columns) == list(final.columns)
    pd.testing.assert_frame_equal(again[numeric], final[numeric], check_exact=True)  # every float's bits
    assert (again.drop(columns=numeric).astype(str) == final.drop(columns=numeric).astype(str)).all().all()
    pd.testing.assert_frame_equal(again_curve, curve, check_exact=True, check_dtype=False)
    train_sweep.summarize(shipped)
    for table in ("aggregates.csv", "probability_of_improvement.csv", "learning_curves.csv"):
        assert (shipped / table).read_text() == (copy / table).read_text(), table
    for table in ("performance_profile.csv",):
        assert (shipped / table).read_text() == (copy / table).read_text(), table
    with pytest.raises(ValueError, match="no runs in"):
        train_sweep.load_runs(tmp_path / "empty")
    spec = yaml.safe_load((shipped / "spec.yaml").read_text())
    spec["grid"]["seed"] = [5000]  # another run id: the shipped rows are not its rows
    (shipped / "spec.yaml").write_text(yaml.safe_dump(spec))
    with pytest.raises(ValueError, match="holds no run of .*train the spec again"):
        train_sweep.load_runs(shipped)
