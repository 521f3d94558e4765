"""Rewrite the absolute checkout paths in tracked files as paths relative to the repository root.

    .venv/bin/python scripts/relativize_paths.py [--check] [--also-root DIR ...] [PATHSPEC ...]

Files written before ``mrsan.stored_paths`` named their files by absolute paths of the
machine that wrote them (``cell.json`` ``experiment``, ``init_actor_from`` in ``experiment.yaml``,
``config.yaml``, ``run.json`` and ``policy.json``, ``done.json`` ``shipped``, command lines,
tracebacks in ``cell.log``). This rewrites every tracked text file (``git grep``'s, limited to
PATHSPEC if given) that names the checkout (``mrsan.run_info.repository_root()``, and each
``--also-root``: another checkout whose runs were committed here):

* JSON and YAML structurally: the file is parsed, every string value has the checkout's prefix
  removed (``<checkout>/results/x`` -> ``results/x``, a bare ``<checkout>`` -> ``.``), and it is
  written back in the format the project writes it (``write_json``: indent 2; ``yaml.safe_dump``,
  keys in order), its final newline (or its lack) kept. A file that does not read back
  byte-identical in that format is left alone and reported, so nothing but those strings change;
* any other text file (logs, tracebacks) line by line, the same prefix removed.

Readers resolve the relative paths against the repository root and still read absolute ones,
so a migrated file means what it meant. Cache keys of ``mrsan table1`` (``results/eval/*/cell.json``)
are never rewritten (a changed key would re-evaluate the cell): such a file is reported instead.
Idempotent: a second run finds nothing. ``--check`` only lists the files that would change
(exit status 1 if any). Exit status 1 also when a file had to be left alone.
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import os
import subprocess
import sys
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mrsan.stored_paths import checkout_roots, stored_strings, strip_checkout  # noqa: E402
from mrsan.run_info import repository_root, write_atomic  # noqa: E402

#: files never rewritten: mrsan table1's cache keys (a changed byte re-evaluates the cell)
KEYED = ("results/eval/*/cell.json",)


def dump_json(data) -> str:
    return json.dumps(data, indent=2, default=str) + "\n"


def dump_yaml(data) -> str:
    return yaml.safe_dump(data, sort_keys=False)


def migrated(text: str, name: str, roots: tuple[str, ...]) -> str:
    """``text`` (the file ``name``) with the checkout's prefix removed; ValueError when a JSON or
    YAML file is not in the format the project writes (then a structural rewrite could change more)."""
    suffix = Path(name).suffix.lower()
    if suffix in (".json", ".yaml", ".yml"):
        load, dump = (json.loads, dump_json) if suffix == ".json" else (yaml.safe_load, dump_yaml)
        try:
            data = load(text)
        except (ValueError, yaml.YAMLError) as err:
            raise ValueError(f"does not parse ({err.__class__.__name__})") from None
        body = text.rstrip("\n")  # a file edited by hand may lack its last newline: kept as it is
        if dump(data).rstrip("\n") != body:
            raise ValueError("does not read back byte-identical in the project's format")
        return dump(stored_strings(data, roots)).rstrip("\n") + text[len(body):]
    return strip_checkout(text, roots)


def names_checkout(text: str, roots: tuple[str, ...]) -> bool:
    return strip_checkout(text, roots) != text


def read_text(path: Path) -> str | None:
    """The file as text, None for a binary one (a NUL byte, or not UTF-8)."""
    data = path.read_bytes()
    if b"\0" in data:
        return None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return None


def candidates(root: Path, roots: tuple[str, ...], pathspecs: list[str]) -> list[str]:
    """The tracked text files (``git grep -I``, working tree) that contain one of ``roots``."""
    patterns = [arg for r in roots for arg in ("-e", r)]
    out = subprocess.run(["git", "grep", "-z", "-I", "-l", "-F", *patterns, "--", *pathspecs], cwd=root,
                         capture_output=True)
    if out.returncode not in (0, 1):  # 1: no file matches
        raise RuntimeError(f"git grep failed in {root}: {out.stderr.decode(errors='replace').strip()}")
    return sorted(n for n in out.stdout.decode().split("\0") if n)


def migrate(root: Path, names: list[str], roots: tuple[str, ...], check: bool = False) -> tuple[list[str], list[str]]:
    """Rewrite (or, with ``check``, only find) the files of ``names`` (relative to ``root``) that name
    a checkout of ``roots``; returns (changed, left alone with the reason)."""
    changed, refused = [], []
    for name in names:
        path = root / name
        if not path.is_file() or path.is_symlink():
            continue
        text = read_text(path)
        if text is None or not names_checkout(text, roots):
            continue
        if any(fnmatch.fnmatch(name, pattern) for pattern in KEYED):
            refused.append(f"{name}: a cache key of mrsan table1 (rewriting it re-evaluates the cell)")
            continue
        try:
            new = migrated(text, name, roots)
        except ValueError as err:
            refused.append(f"{name}: {err}")
            continue
        if names_checkout(new, roots):
            refused.append(f"{name}: still names the checkout after the rewrite (in a key?)")
            continue
        changed.append(name)
        if not check:
            mode = path.stat().st_mode & 0o777
            write_atomic(path, new.encode("utf-8"))  # bytes: a log's carriage returns stay as they are
            os.chmod(path, mode)
    return changed, refused


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="scripts/relativize_paths.py", description=__doc__.split("\n\n")[0])
    p.add_argument("pathspec", nargs="*", help="limit to these tracked paths (git pathspecs; default: all)")
    p.add_argument("--also-root", action="append", default=[], metavar="DIR",
                   help="another checkout's absolute path to strip as well (repeatable)")
    p.add_argument("--check", action="store_true", help="only list the files that would change")
    args = p.parse_args(argv)
    root = repository_root()
    roots = checkout_roots(args.also_root)
    changed, refused = migrate(root, candidates(root, roots, args.pathspec), roots, check=args.check)
    kinds: dict[str, int] = {}
    for name in changed:  # counted by file name (a shipped checkpoint's metadata as <checkpoint>.json)
        kind = "<checkpoint>.json" if name.startswith("results/checkpoints/") else Path(name).name
        kinds[kind] = kinds.get(kind, 0) + 1
    verb = "would rewrite" if args.check else "rewrote"
    print(f"{verb} {len(changed)} file(s)" + (": " + ", ".join(f"{n} {k}" for k, n in sorted(kinds.items()))
                                              if kinds else ""))
    for line in refused:
        print(f"left alone: {line}")
    return 1 if refused or (args.check and changed) else 0


if __name__ == "__main__":
    sys.exit(main())
