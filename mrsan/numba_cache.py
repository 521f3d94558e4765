"""numba's on-disk cache, keyed by the source of every module a kernel can depend on.

numba's own cache (``cache=True``) checks only the file that defines a kernel: after an edit
to a kernel or a constant *imported* from another module, it can go on running the old
machine code. Here the cache lives in a folder named by a hash of every module that holds a
kernel or feeds one (``mrsan/sim/``, ``mrsan/env/``, ``baselines/`` and every other file that
mentions numba), so that any edit among them starts from an empty folder and compiles afresh.

:func:`configure` runs when ``mrsan`` is imported, before any kernel is defined. The folder is
``.numba_cache/<key>`` in the checkout (an editable install), else ``~/.cache/mrsan/numba/<key>``;
``NUMBA_CACHE_DIR``, when set, replaces that base. ``make clean-cache`` removes old folders.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: folders whose every module is hashed (kernels and the constants they freeze at compile time)
KERNEL_FOLDERS = ("mrsan/sim", "mrsan/env", "baselines")


def kernel_sources(root: Path = ROOT) -> list[Path]:
    """The modules behind the kernels: every file of ``KERNEL_FOLDERS``, and every other module of
    the project that mentions numba."""
    files = set()
    for path in [*root.glob("mrsan/**/*.py"), *root.glob("baselines/**/*.py")]:
        rel = path.relative_to(root).as_posix()
        if rel.startswith(tuple(f + "/" for f in KERNEL_FOLDERS)) or "numba" in path.read_text(encoding="utf-8"):
            files.add(path)
    return sorted(files)


def source_key(root: Path = ROOT) -> str:
    """A hash of the kernels' sources (paths and contents) and of the Python version (numba's own
    index already checks numba's version)."""
    h = hashlib.sha256(f"{sys.version_info[:2]}".encode())
    for path in kernel_sources(root):
        h.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def default_base(root: Path = ROOT) -> Path:
    if (root / "pyproject.toml").is_file() and os.access(root, os.W_OK):
        return root / ".numba_cache"
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "mrsan" / "numba"


def configure(root: Path = ROOT) -> Path:
    """Point numba's cache at the folder of the current sources; returns it. Child processes
    inherit it through ``NUMBA_CACHE_DIR`` (already keyed, so they keep it)."""
    key = source_key(root)
    current = os.environ.get("NUMBA_CACHE_DIR")
    if current and Path(current).name == key:
        folder = Path(current)
    else:
        folder = (Path(current) if current else default_base(root)) / key
        os.environ["NUMBA_CACHE_DIR"] = str(folder)
    if "numba" in sys.modules:  # imported before mrsan: numba read its config already
        sys.modules["numba"].config.CACHE_DIR = str(folder)
    return folder
