"""MuJoCo through its public Python API only (issue 21): no private addresses, no hand-made
machine code. The search is the issue's own ``grep -rn "_address\\|llvmlite\\|inttoptr"`` over
the two packages, with one reading: ``dashboard_address`` is a public keyword of Dask's
``LocalCluster``, not an address of anything."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN = re.compile(r"_address|llvmlite|inttoptr")
PUBLIC = re.compile(r"\bdashboard_address\b")  # distributed.LocalCluster(dashboard_address=None)


def test_no_private_address_or_llvm_ir_in_the_packages():
    hits = []
    for package in ("railmr_mj", "controllers"):
        for path in sorted((ROOT / package).rglob("*.py")):
            for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
                if FORBIDDEN.search(PUBLIC.sub("", line)):
                    hits.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()}")
    assert not hits, "\n".join(hits)


def test_the_search_finds_what_it_is_for():
    assert FORBIDDEN.search("addr = model._address") and FORBIDDEN.search("import llvmlite.ir")
    assert not FORBIDDEN.search(PUBLIC.sub("", "LocalCluster(dashboard_address=None)"))
