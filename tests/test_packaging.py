"""What an installed copy contains: every package of the source tree, the models and the scenarios."""

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_package_folder_is_in_pyproject():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for top in ("uavsim", "sensors", "planners", "experiments")
             for p in (ROOT / top).rglob("__init__.py") if "__pycache__" not in p.parts}
    assert found <= listed, f"packages missing from pyproject.toml: {sorted(found - listed)}"
    assert "uavsim.models" in listed


def test_shipped_scenarios_are_package_data():
    from uavsim.paths import scenario_path, scenarios_dir

    names = sorted(p.stem for p in scenarios_dir().glob("*.toml"))
    assert names == ["angled_30", "head_on", "random_5", "standard"]
    assert scenario_path("head_on").parent == ROOT / "uavsim" / "scenarios"
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    assert "scenarios/*.toml" in data["uavsim"]


def test_no_module_of_the_library_is_over_500_lines():
    """Small modules with one job (the redesign's bound): a module that grows past it is split."""
    long = {str(p.relative_to(ROOT)): n for top in ("uavsim", "sensors", "planners") for p in (ROOT / top).rglob("*.py")
            if (n := len(p.read_text().splitlines())) > 500}
    assert not long, long


def test_library_tests_do_not_import_the_studies():
    """Tests mirror the packages; only the tests of experiments (tests/experiments) import experiments."""
    import ast

    offenders = []
    for p in (ROOT / "tests").rglob("*.py"):
        if "experiments" in p.relative_to(ROOT / "tests").parts:
            continue
        for node in ast.walk(ast.parse(p.read_text())):
            mods = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            if any(m == "experiments" or m.startswith("experiments.") for m in mods):
                offenders.append(str(p.relative_to(ROOT)))
    assert not offenders, offenders
