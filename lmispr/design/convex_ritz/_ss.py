"""A small state-space algebra on :class:`lmispr.systems.StateSpaceData` (series, Kronecker, side by side).

python-control's ``series`` and ``append`` would do two of these, but not the
Kronecker products with identities that ``vec(W_o E W_i)`` needs, and its
objects carry more than these plain matrix blocks; the few lines here keep the
approximation objective in numpy.
"""

from __future__ import annotations

import numpy as np

from ...systems import StateSpaceData

__all__ = ['static', 'kron_eye_left', 'kron_eye_right', 'transpose', 'series', 'append_inputs']


def static(D: np.ndarray) -> StateSpaceData:
    p, m = D.shape
    return StateSpaceData(np.zeros((0, 0)), np.zeros((0, m)), np.zeros((p, 0)), D)


def kron_eye_left(k: int, S: StateSpaceData) -> StateSpaceData:       # I_k (x) S
    I = np.eye(k)
    return StateSpaceData(*(np.kron(I, X) for X in (S.A, S.B, S.C, S.D)))


def kron_eye_right(S: StateSpaceData, k: int) -> StateSpaceData:      # S (x) I_k
    I = np.eye(k)
    return StateSpaceData(*(np.kron(X, I) for X in (S.A, S.B, S.C, S.D)))


def transpose(S: StateSpaceData) -> StateSpaceData:
    return StateSpaceData(S.A.T, S.C.T, S.B.T, S.D.T)


def series(first: StateSpaceData, second: StateSpaceData) -> StateSpaceData:
    """``second * first``: the output of ``first`` drives ``second``."""
    n1, n2 = first.A.shape[0], second.A.shape[0]
    A = np.block([[first.A, np.zeros((n1, n2))], [second.B @ first.C, second.A]])
    B = np.vstack([first.B, second.B @ first.D])
    C = np.hstack([second.D @ first.C, second.C])
    return StateSpaceData(A, B, C, second.D @ first.D)


def append_inputs(S1: StateSpaceData, S2: StateSpaceData) -> StateSpaceData:
    """``[S1, S2]``: two systems side by side, sharing the output."""
    n1, n2 = S1.A.shape[0], S2.A.shape[0]
    A = np.block([[S1.A, np.zeros((n1, n2))], [np.zeros((n2, n1)), S2.A]])
    B = np.block([[S1.B, np.zeros((n1, S2.B.shape[1]))], [np.zeros((n2, S1.B.shape[1])), S2.B]])
    return StateSpaceData(A, B, np.hstack([S1.C, S2.C]), np.hstack([S1.D, S2.D]))
