"""The ensemble sits above the run configuration and the run pipeline: importing those does
not import the ensemble, and the ensemble's spec and status tables import no machinery."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import vtcd

SRC = Path(vtcd.__file__).parent
BELOW = ["config", "pipeline.py", "fields", "params", "irregularity", "track", "vehicle",
         "contact"]  # the layers under the ensemble


def loaded_after(statement: str) -> set[str]:
    code = (f"import sys; {statement}; "
            "print(' '.join(m for m in sys.modules if m.startswith('vtcd')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return set(out.stdout.split())


@pytest.mark.parametrize("module", ["vtcd.config", "vtcd.pipeline"])
def test_the_configuration_and_the_pipeline_do_not_import_the_ensemble(module):
    loaded = loaded_after(f"import {module}")
    assert module in loaded
    assert not {m for m in loaded if m.startswith("vtcd.ensemble")}


def test_spec_and_status_load_without_runners_store_or_executors():
    loaded = loaded_after("import vtcd.ensemble.spec, vtcd.ensemble.status")
    machinery = {"vtcd.ensemble.runners", "vtcd.ensemble.store", "vtcd.ensemble.executors",
                 "vtcd.ensemble.run"}
    assert "vtcd.ensemble.spec" in loaded and not loaded & machinery


def imported_modules(path: Path) -> set[str]:
    """Every module a source file imports, at its top or inside a function."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
    return out


@pytest.mark.parametrize("part", BELOW)
def test_no_layer_below_the_ensemble_imports_it_even_inside_a_function(part):
    files = [SRC / part] if part.endswith(".py") else sorted((SRC / part).rglob("*.py"))
    if not files or not files[0].exists():
        pytest.skip(f"{part} is not in this tree")
    for f in files:
        up = {m for m in imported_modules(f) if m == "vtcd.ensemble" or
              m.startswith(("vtcd.ensemble.", "vtcd.studies"))}
        assert not up, f"{f.relative_to(SRC)} imports {sorted(up)}"
