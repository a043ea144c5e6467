"""MuJoCo's passive-force callback for a matrix damping law, and the turns the plants' MuJoCo
calls take across threads (plants.mujoco)."""

from __future__ import annotations

import threading

import mujoco
import numpy as np

# mjcb_passive is one per process, and a multi-threaded Dask worker steps several plants at once.
# Measured: with the callback installed while another thread builds a plant (compile, then its
# linearisation's inverse dynamics), a damped run in a third thread drifts by 1e-4 of its tip
# history, although every call saw its own data and the counts of installs balanced. So this
# module's MuJoCo calls that run mj_passive, and its compiles (MuJoCo refuses to compile while a
# Python callback is installed), take turns in the process: one at a time, the callback installed
# for a damped call only and removed before the next.
_MUJOCO = threading.Lock()


class _Calls:
    """Context for MuJoCo calls that run mj_passive (step, forward, inverse, transition
    derivatives), one at a time in the process (_MUJOCO): with ``passive`` (a damping matrix on the
    beam joints) in the passive forces through the callback, or none (then no idle Python call per
    physics step either: 8 % at N = 24). The callback is this object's own: it needs no lookup by
    model address (a freed model's address is reused by the next one). Never nested. Reusable,
    and cheap enough for every control period."""

    __slots__ = ("D", "force", "callback")

    def __init__(self, passive: np.ndarray | None = None) -> None:
        self.D = None if passive is None else np.ascontiguousarray(passive)
        self.force = None if passive is None else np.empty(len(passive))
        self.callback = None if passive is None else self._passive

    def _passive(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """mjcb_passive: -D qvel on the beam joints, none elsewhere (MuJoCo's own products: 1.4 us
        less per step than numpy's)."""
        mujoco.mju_mulMatVec(self.force, self.D, data.qvel[1:])
        mujoco.mju_subFrom(data.qfrc_passive[1:], self.force)

    def __enter__(self) -> None:
        _MUJOCO.acquire()
        if self.callback is not None:
            mujoco.set_mjcb_passive(self.callback)

    def __exit__(self, *exc) -> None:
        if self.callback is not None:
            mujoco.set_mjcb_passive(None)
        _MUJOCO.release()


_UNDAMPED = _Calls()
