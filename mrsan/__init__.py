"""mrsan: multi-robot cooperative socially-aware navigation (a SAMARL reimplementation)."""

from mrsan.numba_cache import configure as _configure_numba_cache

__version__ = "0.1.0"
_configure_numba_cache()  # before any kernel is defined: a cache keyed by the kernels' sources


def make_env(**overrides):
    """Build the ``mrsan/CircleCrossing-v0`` PettingZoo ParallelEnv.

    Keyword arguments are the env config's YAML keys (see ``mrsan.env.config.EnvConfig``)
    plus ``render_mode``; unknown keys raise a ``ValueError`` naming the valid ones.
    """
    from mrsan.env.parallel_env import make_env as _make_env

    return _make_env(**overrides)


__all__ = ["make_env", "__version__"]
