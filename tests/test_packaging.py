"""The package declares what it imports, and ships the files its metadata names."""

from __future__ import annotations

import ast
import re
import sys
import tomllib

from conftest import ROOT

PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
#: distribution name -> the module it installs, where they differ
MODULE_OF = {"pyyaml": "yaml", "dask[distributed]": "dask"}
#: modules imported directly that a declared distribution requires (and pins) itself
PROVIDED_BY = {"pydantic_core": "pydantic", "zstandard": "mcap", "lz4": "mcap",
               "distributed": "dask"}
#: the tests' own modules
LOCAL = {"conftest", "tests", "reference", "ivp_reference", "hostile"}


def _names(requirements: list[str]) -> set[str]:
    names = {re.split(r"[<>=!~ ;]", r, maxsplit=1)[0].lower() for r in requirements}
    modules = {MODULE_OF.get(n, n) for n in names}
    return modules | {m for m, by in PROVIDED_BY.items() if by in modules}


def _top_level_imports(folder: str) -> set[str]:
    found: set[str] = set()
    for path in (ROOT / folder).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                found.update(a.name.split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                found.add(node.module.split(".")[0])
    return found - set(sys.stdlib_module_names) - {"dpctl", "__future__"}


def test_runtime_dependencies_are_what_the_package_imports() -> None:
    project = PYPROJECT["project"]
    runtime = _names(project["dependencies"])
    optional = {m for reqs in project["optional-dependencies"].values() for m in _names(reqs)}
    imported = _top_level_imports("dpctl")
    assert imported - runtime <= optional, f"undeclared: {imported - runtime - optional}"
    # the optional Dask backend and pandas (the API's DataFrames) are imported lazily;
    # everything else a run needs is a dependency
    assert imported - runtime <= {"dask", "distributed", "pandas"}
    # the sweep's confidence intervals (scipy), dpctl falsify: cma (CMA-ES) and scipy
    # (differential_evolution)
    assert "scipy" in runtime and "scipy" in imported
    assert "cma" in runtime


def test_test_extra_covers_what_the_tests_import() -> None:
    extras = PYPROJECT["project"]["optional-dependencies"]
    available = _names(PYPROJECT["project"]["dependencies"]) | _names(extras["test"])
    missing = _top_level_imports("tests") - available - LOCAL
    assert not missing, f"tests import {missing}, which the test extra does not install"


def test_package_data_names_real_files() -> None:
    patterns = PYPROJECT["tool"]["setuptools"]["package-data"]["dpctl"]
    for pattern in patterns:
        assert list((ROOT / "dpctl").glob(pattern)), f"package-data {pattern!r} matches nothing"
    assert "py.typed" in patterns and (ROOT / "dpctl" / "py.typed").is_file()
