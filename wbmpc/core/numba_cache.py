"""numba's cache of the project's kernels: where it lives, and whether it holds them.

The layers that compile their hot code with numba (the control tick, the whole-body IK,
the torso QP) say so on one line before they compile: :func:`cached` reads numba's own
index of the signatures it has cached for each function.

numba keys a cached function by its own source file only: a kernel that calls kernels
of another module keeps, in its cache, the machine code of those callees (and the
module constants it read) as they were when it was compiled, and an edit of the callee's
module alone does not invalidate it (numba's documented limitation). So that an edited
kernel is never run from stale machine code, :func:`configure` (run by ``import wbmpc``)
points numba's cache at a directory named by a hash of every source file of the package
that defines kernels (imports from numba): ``NUMBA_CACHE_DIR/wbmpc-<hash>`` when the user set
``NUMBA_CACHE_DIR``, else ``wbmpc/__pycache__/numba-<hash>`` beside the sources (the
user's cache directory, ``$XDG_CACHE_HOME/wbmpc`` or ``~/.cache/wbmpc``, when the package
is not writable). Any edit of a kernel module compiles everything once more; the
caches of earlier sources beside them are removed then (:func:`prune_stale`).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1]  # the wbmpc package directory
KERNEL_MARK = b"from numba import"  # a source file holding it defines (or may define) kernels


def sources_key(package: Path = PACKAGE) -> str:
    """16 hex digits of the SHA-256 of the package's kernel sources (path and bytes of
    each ``.py`` file that imports from numba, in path order; caches are skipped)."""
    paths = []
    for root, directories, files in os.walk(package):
        directories[:] = [d for d in directories if d != "__pycache__"]
        paths += [Path(root) / f for f in files if f.endswith(".py")]
    paths = [p for p in paths if p.resolve() != Path(__file__).resolve()]  # (names the mark)
    digest = hashlib.sha256()
    for path in sorted(paths):
        text = path.read_bytes()
        if KERNEL_MARK in text:
            digest.update(path.relative_to(package).as_posix().encode() + b"\0" + text)
    return digest.hexdigest()[:16]


def cache_directory(key: str, environ=os.environ, package: Path = PACKAGE) -> Path:
    """Where :func:`configure` puts numba's cache for the sources of ``key`` (module doc)."""
    user = environ.get("NUMBA_CACHE_DIR")
    if user:
        base = Path(user)
        return base if base.name == f"wbmpc-{key}" else base / f"wbmpc-{key}"  # (a child's)
    beside = package / "__pycache__"
    if os.access(package, os.W_OK) and (not beside.exists() or os.access(beside, os.W_OK)):
        return beside / f"numba-{key}"
    cache = environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(cache) / "wbmpc" / f"numba-{key}"


def prune_stale(directory: Path) -> list[Path]:
    """Remove the caches of earlier sources beside ``directory`` (``numba-*`` siblings in
    the package's own ``__pycache__``: an edited checkout's, which nothing else reads);
    the ones removed. The user's ``NUMBA_CACHE_DIR`` and cache directory, which other
    checkouts may share, are left alone (:func:`configure` prunes only beside the
    sources)."""
    removed = []
    for stale in directory.parent.glob("numba-*"):
        if stale != directory and stale.is_dir():
            shutil.rmtree(stale, ignore_errors=True)
            removed.append(stale)
    return removed


def configure(environ: dict | None = None) -> Path:
    """Point numba's cache at :func:`cache_directory` of the current sources: in the
    process's environment (so that the planner's process and a sweep's workers use it
    too) and in numba's configuration when numba is already imported; or only in
    ``environ`` when given. Returns the directory."""
    target = os.environ if environ is None else environ
    directory = cache_directory(sources_key(), target)
    if environ is None and directory.parent == PACKAGE / "__pycache__":
        prune_stale(directory)
    target["NUMBA_CACHE_DIR"] = str(directory)
    config = sys.modules.get("numba.core.config")
    if environ is None and config is not None:
        config.CACHE_DIR = str(directory)
    return directory


def compile_notice(functions, what: str) -> str | None:
    """The one progress line for ``what`` (e.g. "the control tick") when numba has no
    cached machine code for ``functions`` (it compiles them at their first call); None
    when every one is cached (:func:`cached`)."""
    if cached(functions):
        return None
    return f"compiling {what} (numba, first run only: cached for the next ones)"


def cached(functions) -> bool:
    """Whether every one of ``functions`` (numba dispatchers built with ``cache=True``)
    has machine code in numba's cache; False when numba's internals cannot tell."""
    try:
        return all(bool(f._cache._cache_file._load_index()) for f in functions)
    except Exception:  # numba's internals moved: say it may compile
        return False
