"""Where numba keeps railmr's compiled kernels: one folder per version of the kernel sources.

numba re-compiles a cached kernel only when the kernel's own file changes. A kernel that calls a
kernel of another file (``sim/devices.kernel_force`` calls ``model/mr_damper.spencer_force``)
therefore loads stale machine code once that other file has changed: measured here, a crash
("In 'NRT_adapt_ndarray_to_python', 'descr' is NULL") after an edit of ``mr_damper.py``; a changed
formula would instead give the old physics without a word. An upgrade that leaves old cache files
in place does the same.

So the cache lives in a folder named by a hash of every source file of ``railmr_mj`` and
``controllers`` that imports numba (``kernel_sources``): any change to a kernel, or to a kernel
it calls, starts a fresh folder. The rule that makes this complete: a kernel reads no
module-level constant of a file without numba (pass it as an argument or define it in a kernel
file); ``tests/test_numba_cache.py`` checks it. The folder is
``$XDG_CACHE_HOME/railmr/numba/<hash>`` (``~/.cache`` without XDG_CACHE_HOME), or
``$NUMBA_CACHE_DIR/railmr-<hash>`` when the user set NUMBA_CACHE_DIR; where neither can be
written, a folder under the system's temporary directory. It is set through NUMBA_CACHE_DIR (so
worker processes inherit it) before any railmr kernel is defined; old folders are not removed.
"""

from __future__ import annotations

import hashlib
import os
import re
import sys
import tempfile
from pathlib import Path

__all__ = ["PACKAGES", "kernel_sources", "source_hash", "cache_dir", "configure"]

PACKAGES = ("railmr_mj", "controllers")
_USES_NUMBA = re.compile(rb"^\s*(from numba\b|import numba\b)", re.MULTILINE)
_PREFIX = "railmr-"


def _package_roots() -> list[Path]:
    here = Path(__file__).resolve().parent
    return [here.parent / name for name in PACKAGES]


def kernel_sources(roots: list[Path] | None = None) -> list[Path]:
    """Every ``.py`` file under ``roots`` (default: the two packages) that imports numba, sorted."""
    return [p for root in (_package_roots() if roots is None else roots)
            for p in sorted(root.rglob("*.py")) if _USES_NUMBA.search(p.read_bytes())]


def source_hash(roots: list[Path] | None = None) -> str:
    """16 hex digits of SHA-256 over the kernel sources' paths (from the packages' parent) and
    contents."""
    h = hashlib.sha256()
    for root in _package_roots() if roots is None else roots:
        for p in kernel_sources([root]):
            h.update(p.relative_to(root.parent).as_posix().encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        return os.access(folder, os.W_OK)
    except OSError:
        return False


def cache_dir(digest: str | None = None) -> Path:
    """The cache folder of these kernel sources (module docstring), created."""
    digest = digest or source_hash()
    user = os.environ.get("NUMBA_CACHE_DIR", "")
    if user and Path(user).name.startswith(_PREFIX):  # set by configure() in a parent process
        user = str(Path(user).parent)
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "railmr" / "numba"
    for folder in ([Path(user) / f"{_PREFIX}{digest}"] if user else []) + [base / f"{_PREFIX}{digest}"]:
        if _writable(folder):
            return folder
    return Path(tempfile.mkdtemp(prefix=f"{_PREFIX}numba-{digest}-"))


def configure() -> Path:
    """Point numba's cache at :func:`cache_dir` (idempotent); returns the folder."""
    current = os.environ.get("NUMBA_CACHE_DIR", "")
    digest = source_hash()
    if current and Path(current).name == f"{_PREFIX}{digest}":
        folder = Path(current)
    else:
        folder = cache_dir(digest)
        os.environ["NUMBA_CACHE_DIR"] = str(folder)
    config = sys.modules.get("numba.core.config")
    if config is not None:  # numba already imported: its config has read the environment
        config.CACHE_DIR = str(folder)
    return folder
