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
file); ``tests/test_numba_cache.py`` checks it. The folder is ``<base>/railmr-<hash>``, the base
the first that can be used of: the user's NUMBA_CACHE_DIR, ``$XDG_CACHE_HOME/railmr/numba`` (or
``~/.cache/railmr/numba``), a folder of this user's own (mode 0700) under the temporary
directory. configure() sets NUMBA_CACHE_DIR to the folder and RAILMR_NUMBA_CACHE_BASE to the
base, so that worker processes find the same folder. Setting NUMBA_CACHE_DIR moves the cache of
any other numba code in the process (and its children) into that folder too; old folders are not
removed.

Who calls configure(), and when: numba chooses a kernel's cache folder when the kernel is
defined, that is when its module is imported, so configure() must run before the first module
with kernels is imported. Importing a railmr module never calls it (it would change the process's
environment as a side effect); the callers are explicit: the ``railmr`` entry point
(``apps/launch.py``) first thing, the public API (``railmr_mj.simulate`` and the lazily loaded
names of ``railmr_mj``) before it imports the simulation stack, the forkserver before it starts
(its workers inherit the folder), and tests/conftest.py. A script that imports
``railmr_mj.sim`` and friends directly calls ``railmr_mj.numba_cache.configure()`` first;
without it numba uses its own cache locations (and its stale-kernel limitation above).
"""

from __future__ import annotations

import hashlib
import os
import re
import sys
import tempfile
from pathlib import Path

__all__ = ["PACKAGES", "BASE_VARIABLE", "kernel_sources", "source_hash", "cache_base", "configure",
           "warm_marker", "is_warm", "mark_warm"]

PACKAGES = ("railmr_mj", "controllers")
_USES_NUMBA = re.compile(rb"^\s*(from numba\b|import numba\b)", re.MULTILINE)
_PREFIX = "railmr-"
BASE_VARIABLE = "RAILMR_NUMBA_CACHE_BASE"  # the base folder chosen, for child processes


def _package_roots() -> list[Path]:
    here = Path(__file__).resolve().parent
    return [here.parent / name for name in PACKAGES]


_PACKAGE_SOURCES: list[Path] = []  # the two packages' kernel files, found once per process


def kernel_sources(roots: list[Path] | None = None) -> list[Path]:
    """Every ``.py`` file under ``roots`` (default: the two packages) that imports numba, sorted.

    The packages' list is searched once per process (reading every source: about 45 ms, which
    every simulating command paid through :func:`warm_marker`, so each in-process CLI call of
    the tests); which files import numba does not change while railmr runs, and the marker
    still reads each file's modification time at every call."""
    if roots is None:
        if not _PACKAGE_SOURCES:
            _PACKAGE_SOURCES.extend(_kernel_files(_package_roots()))
        return list(_PACKAGE_SOURCES)
    return _kernel_files(roots)


def _kernel_files(roots: list[Path]) -> list[Path]:
    return [p for root in roots for p in sorted(root.rglob("*.py")) if _USES_NUMBA.search(p.read_bytes())]


def source_hash(roots: list[Path] | None = None) -> str:
    """16 hex digits of SHA-256 over the kernel sources' paths (from the packages' parent) and
    contents."""
    h = hashlib.sha256()
    for root in _package_roots() if roots is None else roots:
        for p in kernel_sources([root]):
            h.update(p.relative_to(root.parent).as_posix().encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def _home_cache() -> Path | None:
    """``$XDG_CACHE_HOME`` or ``~/.cache``, or None where there is no home to be found."""
    if os.environ.get("XDG_CACHE_HOME"):
        return Path(os.environ["XDG_CACHE_HOME"])
    try:
        return Path.home() / ".cache"
    except (RuntimeError, KeyError):  # no HOME and no passwd entry (containers with any uid)
        return None


def _private_temp() -> Path:
    """A folder of this user's own under the system's temporary directory."""
    uid = getattr(os, "getuid", lambda: None)()
    return Path(tempfile.gettempdir()) / (f"railmr-numba-{uid}" if uid is not None else "railmr-numba")


def _usable(base: Path, private: bool) -> bool:
    """``base`` exists or was made, and is writable; a ``private`` one (in a folder anyone can
    write to) must also be this user's and closed to others: numba's cache index is a pickle."""
    try:
        base.mkdir(mode=0o700, parents=True, exist_ok=True)
        st = base.stat()
    except OSError:
        return False
    if private and hasattr(os, "getuid") and (st.st_uid != os.getuid() or st.st_mode & 0o077):
        return False
    return os.access(base, os.W_OK)


def cache_base() -> Path:
    """The folder that holds railmr's cache folders (module docstring): the one a parent
    process chose (``RAILMR_NUMBA_CACHE_BASE``), else the user's NUMBA_CACHE_DIR, the home
    cache, or a private folder under the temporary directory, the first that can be used."""
    if os.environ.get(BASE_VARIABLE):
        return Path(os.environ[BASE_VARIABLE])
    candidates = []  # (folder, private)
    if os.environ.get("NUMBA_CACHE_DIR"):
        candidates.append((Path(os.environ["NUMBA_CACHE_DIR"]), False))
    home = _home_cache()
    if home is not None:
        candidates.append((home / "railmr" / "numba", False))
    candidates.append((_private_temp(), True))
    for base, private in candidates:
        if _usable(base, private):
            return base
    return Path(tempfile.mkdtemp(prefix="railmr-numba-"))  # private by construction (mode 0700)


_CONFIGURED: list[Path] = []  # the folder this process chose (hashing the sources once)


def configure() -> Path:
    """Point numba's cache at ``cache_base()/railmr-<hash>`` (idempotent; a child process
    inherits the base and finds the same folder); returns the folder. Call it before importing
    a module that defines kernels (module docstring)."""
    if _CONFIGURED and os.environ.get("NUMBA_CACHE_DIR") == str(_CONFIGURED[0]):
        return _CONFIGURED[0]  # the API calls this on every use: hash the sources once
    base = cache_base()
    folder = base / f"{_PREFIX}{source_hash()}"
    folder.mkdir(parents=True, exist_ok=True)
    os.environ[BASE_VARIABLE] = str(base)
    os.environ["NUMBA_CACHE_DIR"] = str(folder)
    config = sys.modules.get("numba.core.config")
    if config is not None:  # numba already imported: its config has read the environment
        config.CACHE_DIR = str(folder)
    _CONFIGURED[:] = [folder]
    return folder


def warm_marker() -> Path:
    """The file ``railmr compile`` (``railmr_mj/apps/precompile.py``) leaves in the configured
    cache folder once every kernel is compiled there. Its name hashes the kernel sources' paths
    and modification times as well, because numba keys its cache on both: another checkout of
    the same sources, or a touched file, compiles again and has no marker."""
    h = hashlib.sha256()
    for p in kernel_sources():
        st = p.stat()
        h.update(f"{p}\0{st.st_mtime_ns}\0{st.st_size}\0".encode())
    return configure() / f"compiled-{h.hexdigest()[:16]}"


def is_warm() -> bool:
    """Whether this install's kernels were compiled into the cache (:func:`warm_marker`)."""
    return warm_marker().exists()


def mark_warm() -> None:
    """Record that every kernel of this install is in the cache (:func:`warm_marker`)."""
    warm_marker().touch()
