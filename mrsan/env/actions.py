"""The one check every action batch passes before it reaches the simulator: finite numbers only.

``BatchedWorld.step`` calls it (so the ParallelEnv and the native vec backend are covered),
and the training vec env calls it before actions leave the main process (SuperSuit may step
the env copies in subprocesses, where an error would surface as a worker's traceback).
"""

from __future__ import annotations

import numpy as np


def check_finite_actions(actions: np.ndarray) -> None:
    """Raise a one-line ``ValueError`` naming the first robot whose action is NaN or inf.

    :param actions: ``[env copies, robots, action dim]``
    """
    bad = ~np.isfinite(actions)
    if bad.any():
        e, i, _ = np.argwhere(bad)[0]
        raise ValueError(f"action of robot_{i} in env copy {e} is {np.asarray(actions[e, i]).tolist()!r}; "
                         "actions must be finite numbers (no NaN or inf)")
