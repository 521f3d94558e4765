"""numba's cache folder is keyed by the kernels' sources (mrsan/numba_cache.py): an edit to any
module a kernel can depend on starts an empty cache, so no stale machine code runs."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

from mrsan.numba_cache import configure, source_key


def _tree(root: Path) -> None:
    for rel, text in {"mrsan/sim/kernel.py": "X = 1\n", "mrsan/env/obs.py": "Y = 2\n",
                      "mrsan/marl/vec.py": "import numba\n", "mrsan/plots.py": "Z = 3\n",
                      "baselines/orca.py": "W = 4\n"}.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)


def test_the_key_follows_every_module_a_kernel_can_depend_on_and_no_other(tmp_path):
    _tree(tmp_path)
    key = source_key(tmp_path)
    assert key == source_key(tmp_path)
    for rel in ("mrsan/sim/kernel.py", "mrsan/env/obs.py", "mrsan/marl/vec.py", "baselines/orca.py"):
        path = tmp_path / rel
        before = path.read_text()
        path.write_text(before + "# edited\n")
        assert source_key(tmp_path) != key, rel
        path.write_text(before)
    (tmp_path / "mrsan/plots.py").write_text("Z = 4\n")  # no kernel reads it
    assert source_key(tmp_path) == key


def test_configure_keys_the_folder_and_keeps_an_already_keyed_one(tmp_path, monkeypatch):
    _tree(tmp_path)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "base"))
    folder = configure(tmp_path)
    assert folder == tmp_path / "base" / source_key(tmp_path)
    assert os.environ["NUMBA_CACHE_DIR"] == str(folder)
    assert configure(tmp_path) == folder  # a child process inherits the keyed folder as it is


def test_a_kernel_compiled_after_importing_mrsan_caches_in_the_keyed_folder(tmp_path):
    (tmp_path / "tiny_kernel.py").write_text(textwrap.dedent("""
        import numba

        @numba.njit(cache=True)
        def add(a, b):
            return a + b
    """))
    for numba_first in (False, True):
        base = tmp_path / f"cache_{numba_first}"
        script = ("import numba\n" if numba_first else "") + textwrap.dedent("""
            import os, mrsan, tiny_kernel
            assert tiny_kernel.add(1, 2) == 3
            print(os.environ["NUMBA_CACHE_DIR"])
        """)
        env = dict(os.environ, NUMBA_CACHE_DIR=str(base), PYTHONPATH=str(tmp_path))
        done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        folder = Path(done.stdout.strip())
        assert folder.parent == base and folder.name == source_key()
        assert list(folder.rglob("*.nbi")), f"numba imported first={numba_first}: nothing cached in {folder}"
