"""The committed results/ are what the code produces."""

from pathlib import Path

import pandas as pd

from experiments import demo

RESULTS = Path(__file__).resolve().parents[1] / "results"


def test_demo_movement_regenerates_the_committed_csv(tmp_path):
    demo.run(tmp_path, seed=0)
    fresh = pd.read_csv(tmp_path / "demo_movement.csv")
    committed = pd.read_csv(RESULTS / "demo_movement.csv")
    pd.testing.assert_frame_equal(fresh, committed, rtol=1e-6, atol=1e-9)
    assert (RESULTS / "demo_movement.png").stat().st_size > 10_000


def test_readme_tables_are_the_committed_results():
    from experiments.report import readme_blocks

    readme = (RESULTS.parent / "README.md").read_text()
    for name, table in readme_blocks(RESULTS).items():
        assert f"<!-- {name} -->\n{table}\n<!-- /{name} -->" in readme, name


def test_package_docstrings_list_every_module_and_command():
    """A newcomer's map: each package's docstring names all its modules; the CLI's names all
    its subcommands."""
    import importlib

    from experiments.cli import build_parser

    root = RESULTS.parent
    for package in ("controllers", "rehab_env", "agents", "experiments"):
        doc = importlib.import_module(package).__doc__
        block = doc.split("Modules:", 1)[1].splitlines()
        listed = {
            line.split()[0] for line in block if line.startswith("    ") and not line.startswith("     ")
        }
        modules = {m.stem for m in (root / package).glob("*.py") if not m.name.startswith("__")}
        assert listed == modules, package  # each module on a line of its own, and no stale one
    import experiments.cli as cli

    commands = build_parser()._subparsers._group_actions[0].choices  # type: ignore[union-attr]
    block = cli.__doc__.split("Subcommands:", 1)[1].splitlines()
    assert {line.split()[0] for line in block if line.startswith("    ")} == set(commands)
