"""MuJoCo's passive-force callback for a matrix damping law, and the turns the plants' MuJoCo
calls take across threads (plants.mujoco)."""

from __future__ import annotations

import threading

import mujoco
import numpy as np
from scipy.linalg import blas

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

    __slots__ = ("D", "callback", "_data", "_qvel", "_qfrc")

    def __init__(self, passive: np.ndarray | None = None) -> None:
        self.D = None if passive is None else np.asfortranarray(passive)  # BLAS's order: no copy per call
        self.callback = None if passive is None else self._passive
        self._data = self._qvel = self._qfrc = None

    def _passive(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """mjcb_passive: qfrc_passive -= D qvel on the beam joints, in place in one BLAS call (2.2 us
        per physics step with the callback's own 0.9; MuJoCo's product and subtraction: 2.65), on
        views of the data last seen, held with it (so ``is`` cannot meet a reused address; new
        views would cost 1.2 us per step)."""
        if data is not self._data:
            self._data, self._qvel, self._qfrc = data, data.qvel[1:], data.qfrc_passive[1:]
        blas.dgemv(-1.0, self.D, self._qvel, 1.0, self._qfrc, overwrite_y=True)

    def __enter__(self) -> None:
        _MUJOCO.acquire()
        if self.callback is not None:
            mujoco.set_mjcb_passive(self.callback)

    def __exit__(self, *exc) -> None:
        if self.callback is not None:
            mujoco.set_mjcb_passive(None)
        _MUJOCO.release()


_UNDAMPED = _Calls()
