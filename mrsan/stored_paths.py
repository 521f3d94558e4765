"""Paths as the project stores them in the files it writes: relative to the repository root.

Run folders, sweep cells, checkpoint metadata and evaluation records name other files: the
experiment a sweep cell was made from (``cell.json``), the policy a curriculum cell's actor
starts from (``train.init_actor_from`` in ``experiment.yaml``/``config.yaml``, and
``init_actor_from.source`` in ``run.json`` and ``policy.json``), where a policy was shipped
(``done.json``), the checkpoint and configuration an evaluation read (``run.json``), the
command lines of every run. A path inside the checkout is stored **relative to the repository
root** (:func:`mrsan.run_info.repository_root`), so that a clone in another folder, or on
another machine, reads the same files; a path outside the checkout stays absolute (it is a
file of this machine in any case, and never in a tracked folder). Command lines and logs keep
their text, with the checkout's prefix removed (``<checkout>/results/x`` -> ``results/x``).

Readers resolve a stored path with :func:`resolve_stored`: absolute (files written before this
rule) as it is, relative against the repository root (or, failing that, the current folder).

Its own code decides no number, but ``mrsan eval`` uses it to write ``run.json``, and an
evaluation runs only hashed result code or entry points, so it is listed with the hashed
sources (``mrsan.run_info.RESULT_CODE_COMMON``). Training, sweeps, tables and the commands read
it from here: the package root, below all of them.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any, Iterable

from mrsan.run_info import provenance, repository_root


def checkout_roots(extra: Iterable[str | Path] = ()) -> tuple[str, ...]:
    """The checkout's absolute path as written (and with symlinks resolved), plus ``extra`` ones
    (other checkouts whose files were written elsewhere), longest first."""
    root = repository_root()
    roots = {os.path.abspath(root), os.path.realpath(root)}
    roots |= {os.path.abspath(p) for p in extra}
    return tuple(sorted((r.rstrip("/") for r in roots if r.rstrip("/")), key=len, reverse=True))


def stored_path(path: str | Path | None) -> str | None:
    """``path`` as a file should store it: relative to the repository root when inside the checkout
    (``"."`` for the root itself), else absolute. A relative ``path`` is taken relative to the
    current folder, as a command line gives it. None stays None."""
    if path is None:
        return None
    given = Path(path)
    absolute = os.path.abspath(given)
    for candidate in dict.fromkeys((absolute, os.path.realpath(absolute))):
        for root in checkout_roots():
            if candidate == root or candidate.startswith(root + os.sep):
                return Path(os.path.relpath(candidate, root)).as_posix()
    return absolute


def resolve_stored(path: str | Path) -> Path:
    """A stored path as a file to open: absolute as it is; relative against the repository root,
    or against the current folder when only that holds it (records written relative to it)."""
    p = Path(path)
    if p.is_absolute():
        return p
    in_repo = repository_root() / p
    return in_repo if in_repo.exists() or not p.exists() else p


def strip_checkout(text: str, roots: Iterable[str] | None = None) -> str:
    """``text`` (a command line, a log, a traceback) with every absolute path into the checkout made
    relative to it: ``<checkout>/`` is removed, a bare ``<checkout>`` becomes ``.``. A name that
    merely starts like the checkout (``<checkout>2/``) or ends like it (``/mnt<checkout>``) is left alone."""
    for root in (checkout_roots() if roots is None else roots):
        pattern = r"(?<![\w.+/-])" + re.escape(root.rstrip("/")) + r"(?:(/)|(?![\w.+-]))"
        text = re.sub(pattern, lambda m: "" if m.group(1) else ".", text)
    return text


def stored_provenance() -> dict[str, Any]:
    """:func:`mrsan.run_info.provenance` with the checkout's prefix removed from its command line."""
    info = provenance()
    info["command"] = strip_checkout(info["command"])
    return info


def stored_strings(data: Any, roots: Iterable[str] | None = None) -> Any:
    """``data`` (parsed JSON or YAML) with :func:`strip_checkout` applied to every string in it,
    keys and structure unchanged: how an old record is migrated, field by field."""
    roots = tuple(checkout_roots() if roots is None else roots)
    if isinstance(data, dict):
        return {k: stored_strings(v, roots) for k, v in data.items()}
    if isinstance(data, list):
        return [stored_strings(v, roots) for v in data]
    if isinstance(data, str):
        return strip_checkout(data, roots)
    return data
