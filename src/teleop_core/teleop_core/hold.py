"""The link-loss hold law, pure: damp the arm to rest instead of tracking a lost remote.

While a side holds, it stops tracking the remote sample and applies the damping law
``tau = -hold_damping * qdot``, clipped to +-torque_limit per joint (:func:`hold_torque`). The
ramps into and out of the hold, and the modes, are the side's supervisor's
(``teleop_runtime.side_mode``). See docs/safety.md.
"""

from __future__ import annotations

import numpy as np

__all__ = ['hold_torque']


def hold_torque(qd: object, damping: float, torque_limit: float) -> np.ndarray:
    """The hold law ``-damping * qd``, clipped per joint to +-torque_limit.

    A joint whose velocity is not finite (unknown) gets 0.
    """
    v = np.asarray(qd, dtype=float).reshape(2)
    return np.where(np.isfinite(v), np.clip(-damping * v, -torque_limit, torque_limit), 0.0)
