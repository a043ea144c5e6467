"""MuJoCo's passive-force callback for a matrix damping law, and the turns the plants' MuJoCo
calls take across threads (plants.mujoco)."""

from __future__ import annotations

import threading

import mujoco
import numpy as np

_current = threading.local()  # .entry: (D on the beam joints, D qvel) of the thread's damped call, or None


def _passive(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """mjcb_passive: the damping matrix of the calling thread's damped call (MuJoCo calls it in
    the thread that steps) on the beam joints, none elsewhere (MuJoCo's own products: 1.4 us less
    per step than numpy's). Read per thread, not per model address: a freed model's address is
    reused by the next one, and its finaliser may run after that one is made."""
    entry = getattr(_current, "entry", None)
    if entry is not None:
        D, force = entry
        mujoco.mju_mulMatVec(force, D, data.qvel[1:])
        mujoco.mju_subFrom(data.qfrc_passive[1:], force)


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
    derivatives), one at a time in the process (_MUJOCO): with ``passive`` (a damping matrix on the beam joints) in the
    passive forces, or none (then no idle Python call per physics step either: 8 % at N = 24).
    Never nested. Reusable, and cheap enough for every control period."""

    __slots__ = ("entry",)

    def __init__(self, passive: np.ndarray | None = None) -> None:
        self.entry = None if passive is None else (np.ascontiguousarray(passive), np.empty(len(passive)))

    def __enter__(self) -> None:
        _MUJOCO.acquire()
        if self.entry is not None:
            _current.entry = self.entry
            mujoco.set_mjcb_passive(_passive)

    def __exit__(self, *exc) -> None:
        if self.entry is not None:
            mujoco.set_mjcb_passive(None)
            _current.entry = None
        _MUJOCO.release()


_UNDAMPED = _Calls()
