"""The metric registry sits below sim/ (``railmr_mj/metric_registry.py``): ``Result.rms`` reads
it without importing analysis/, and the built-in metrics, which analysis/ registers, are there in
one order however the process got to them."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_PRINT = "from railmr_mj import metric_registry as r; print(json.dumps(r.metric_units()))"


def _units_after(first_import: str) -> dict[str, str]:
    """metric_units() of a fresh process that imported ``first_import`` first."""
    code = f"import json; {first_import}; {_PRINT}"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout
    return json.loads(out)


@pytest.mark.slow
def test_the_builtins_load_in_one_order_whichever_module_comes_first():
    via_registry = _units_after("import railmr_mj.metric_registry")  # loaded by name on first use
    assert via_registry == _units_after("import railmr_mj.analysis.comfort")  # comfort first
    assert via_registry == _units_after("import railmr_mj.sim.scenario")
    names = list(via_registry)
    assert names[0] == "vertical" and any(n.startswith("comfort_") for n in names)
    assert max(i for i, n in enumerate(names) if not n.startswith("comfort_")) < \
        min(i for i, n in enumerate(names) if n.startswith("comfort_"))  # the RMS set, then comfort
    assert via_registry["vertical"] == "m/s²"


def test_the_registry_imports_no_layer_of_railmr():
    """Only the package and top-level modules of railmr_mj come with it: no model, sim,
    analysis or controllers until the first evaluation."""
    code = ("import sys; import railmr_mj.metric_registry; "
            "print(sorted(m for m in sys.modules if m.startswith(('railmr_mj', 'controllers'))))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout
    loaded = ast.literal_eval(out)
    assert "railmr_mj.metric_registry" in loaded
    layers = {"model", "sim", "analysis", "reproduction", "apps"}
    above_base = [m for m in loaded if m.startswith("controllers") or
                  ("." in m and m.split(".")[1] in layers)]
    assert above_base == []
