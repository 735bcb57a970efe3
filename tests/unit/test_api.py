"""The public API: imported on first use, and naming the library's objects."""

import subprocess
import sys

import pytest


def test_import_vtcd_imports_nothing_else():
    code = "import sys, vtcd; print(sorted(m for m in sys.modules if m.startswith('vtcd')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "['vtcd', 'vtcd.lazy']"  # the package and its lazy-name helper


def test_public_names_are_the_library_objects():
    import vtcd
    from vtcd.config import RunConfig
    from vtcd.pipeline import BuiltRun, build, run

    assert (vtcd.run, vtcd.build, vtcd.BuiltRun, vtcd.RunConfig) == (run, build, BuiltRun,
                                                                      RunConfig)
    assert set(vtcd.__all__) <= set(dir(vtcd))
    with pytest.raises(AttributeError, match="no attribute 'simulate'"):
        vtcd.simulate  # noqa: B018
