"""The energy certificate of a mechanical model given in physical first-order coordinates.

A structure ``M q'' + C_d q' + K q = F u`` with the collocated velocity output ``y = F' q'`` is usually
handed over as ``x = [q; q']``,

``A = [[0, I], [X, Y]]``, ``B = [0; B_2]``, ``C = [0, C_2]``, ``D`` (``X = -M^-1 K``, ``Y = -M^-1 C_d``,
``B_2 = M^-1 F``, ``C_2 = F'``),

and then its stored energy ``x' P x / 2`` with ``P = blkdiag(K, M)`` is a PR certificate: ``P B = C'`` and
``P A + A' P = blkdiag(0, -2 C_d) <= 0`` (with ``D + D' >= 0`` the KYP matrix is block diagonal). The
Riccati and invariant-subspace routes do not see it when the
damping is not proportional (a discrete dashpot, a damped joint): the modal terms are then not PR one by
one, and the zero of ``G`` at ``s = 0`` (velocity output) leaves a reduced problem whose margin is the
damping itself, ``1e-7`` of the stiffness. This route recovers ``M`` from the data alone, up to one factor
per mode:

- the eigenvectors ``V`` of ``X`` are the mode shapes (``X`` is similar to the symmetric
  ``-M^-1/2 K M^-1/2``), so every symmetric ``M`` with ``M X`` symmetric is ``V^-T diag(d) V^-1`` (distinct
  eigenvalues);
- ``M B_2 = C_2'`` fixes ``d_k``: ``d_k (V^-1 B_2)_k = (V' C_2')_k`` (least squares over the inputs).

Then ``K = -M X`` (symmetrised) and ``P = blkdiag(K, M)`` go to the independent check
(:func:`lmispr.certify.checks.kyp.check_certificate`), which decides: nothing here is trusted. Only the
non-strict (PR) certificate is built: ``P A + A' P`` is singular on the positions, so it cannot prove SPR.
Tried first by ``certify_pr(method="auto")`` when the data have the physical form (it costs a few
``n^3`` products), before the exact route.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from ...systems import StateSpaceData, symmetrize
from ..checks.kyp import check_certificate
from ..numerics.reduction import feedthrough_split, polish_equality
from ..numerics.verdict import Verdict
from .routes import Outcome

__all__ = ["physical_form", "momentum_form", "physical_energy_certificate"]

#: Imaginary parts of the eigenvalues of ``X`` up to this fraction of their modulus are rounding.
IMAG_RTOL = 1e-6


def physical_form(data: StateSpaceData) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """``(X, Y, B_2, C_2)`` when ``data`` has the physical first-order form with velocity output, else None.

    The form is recognised exactly: ``A[:n/2, :n/2] = 0``, ``A[:n/2, n/2:] = I``, ``B[:n/2] = 0`` and
    ``C[:, :n/2] = 0``.

    Examples
    --------
    >>> d = StateSpaceData(np.array([[0.0, 1.0], [-4.0, -0.1]]), np.array([[0.0], [2.0]]),
    ...                    np.array([[0.0, 1.0]]), np.zeros((1, 1)))
    >>> [x.tolist() for x in physical_form(d)]
    [[[-4.0]], [[-0.1]], [[2.0]], [[1.0]]]
    """
    h = _zero_blocks(data)
    if h is None or not np.array_equal(data.A[:h, h:], np.eye(h)):
        return None
    A, B, C = data.A, data.B, data.C
    return A[h:, :h], A[h:, h:], B[h:], C[:, h:]


def _zero_blocks(data: StateSpaceData) -> int | None:
    """``n / 2`` when ``A[:n/2, :n/2]``, ``B[:n/2]`` and ``C[:, :n/2]`` are exactly zero, else None."""
    A, B, C = data.A, data.B, data.C
    n = A.shape[0]
    if n == 0 or n % 2:
        return None
    h = n // 2
    if np.any(A[:h, :h] != 0) or np.any(B[:h] != 0) or np.any(C[:, :h] != 0):
        return None
    return h


def momentum_form(data: StateSpaceData, rtol: float = 1e-12) -> tuple[np.ndarray, np.ndarray] | None:
    """``(-A_21, A_12)`` symmetrised when ``x = [q; p]`` with momenta ``p = M q'`` (then ``P = blkdiag(K, M^-1)``).

    The form: ``A = [[0, M^-1], [-K, -C_d M^-1]]``, ``B = [0; F]``, ``C = [0, F' M^-1]``; recognised by the
    zero blocks and ``A_12``, ``A_21`` symmetric to ``rtol`` (a computed ``M^-1`` is symmetric only to
    rounding).

    Examples
    --------
    >>> d = StateSpaceData(np.array([[0.0, 0.5], [-4.0, -0.05]]), np.array([[0.0], [1.0]]),
    ...                    np.array([[0.0, 0.5]]), np.zeros((1, 1)))
    >>> [x.tolist() for x in momentum_form(d)]
    [[[4.0]], [[0.5]]]
    """
    h = _zero_blocks(data)
    if h is None:
        return None
    A12, A21 = data.A[:h, h:], data.A[h:, :h]
    for X in (A12, A21):
        if not np.all(np.isfinite(X)) or np.linalg.norm(X - X.T) > rtol * max(np.linalg.norm(X), 1e-300):
            return None
    return symmetrize(-A21), symmetrize(A12)


def physical_energy_certificate(data: StateSpaceData, tols: Mapping[str, float]) -> Outcome | None:
    """A checked PR certificate ``blkdiag(K, M)`` for a model in physical coordinates, or None.

    None when the data are not in the physical or momentum form, ``D + D'`` is not positive semidefinite, the
    eigenvalues of ``X`` are not real and negative, a mode is not reached by the inputs, a recovered mass
    factor is not positive, or the independent check rejects ``P`` (then ``evidence`` of the caller is
    unchanged).

    Examples
    --------
    >>> from lmispr.certify.api import DEFAULT_TOLERANCES
    >>> M, K, Cd = np.diag([1.0, 2.0]), np.array([[3.0, -1.0], [-1.0, 1.0]]), np.diag([0.0, 0.05])
    >>> Mi, F = np.linalg.inv(M), np.array([[1.0], [0.0]])
    >>> A = np.block([[np.zeros((2, 2)), np.eye(2)], [-Mi @ K, -Mi @ Cd]])
    >>> d = StateSpaceData(A, np.vstack([np.zeros((2, 1)), Mi @ F]), np.hstack([np.zeros((1, 2)), F.T]),
    ...                    np.zeros((1, 1)))
    >>> out = physical_energy_certificate(d, DEFAULT_TOLERANCES)
    >>> out.verdict.value, bool(np.allclose(out.P, np.block([[K, np.zeros((2, 2))], [np.zeros((2, 2)), M]])))
    ('certified', True)
    """
    R = data.D + data.D.T
    if R.size and np.linalg.eigvalsh(R)[0] < 0:
        return None                              # D + D' not PSD: not PR (the other routes refute it)
    null_dim = feedthrough_split(data.D, tol=float(tols.get("feedthrough_tol", 1e-12))).null_dim
    form = physical_form(data)
    if form is None:
        mom = momentum_form(data)
        if mom is None:
            return None
        h = mom[0].shape[0]
        P = np.block([[mom[0], np.zeros((h, h))], [np.zeros((h, h)), mom[1]]])
        return _checked(data, P, "energy blkdiag(K, M^-1) of the momentum coordinates", tols, null_dim)
    X, Y, B2, C2 = form
    h = X.shape[0]
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(Y))):
        return None
    lam, V = np.linalg.eig(X)
    if np.iscomplexobj(lam):
        if np.any(np.abs(lam.imag) > IMAG_RTOL * np.maximum(np.abs(lam), 1e-300)):
            return None
        lam, V = lam.real, V.real
    if not np.all(lam < 0):
        return None
    try:
        Vi = np.linalg.inv(V)
    except np.linalg.LinAlgError:
        return None
    a = Vi @ B2                                  # (V^-1 B_2)_k: the modal inputs
    b = V.T @ C2.T                               # (V' C_2')_k
    na = np.sum(a * a, axis=1)
    if not np.all(na > 1e-24 * float(np.max(na))):
        return None                              # a mode the inputs do not reach: d_k is not determined
    d = np.sum(a * b, axis=1) / na
    if not np.all(d > 0):
        return None
    M = symmetrize(Vi.T @ (d[:, None] * Vi))
    K = symmetrize(-(M @ X))
    P = np.block([[K, np.zeros((h, h))], [np.zeros((h, h)), M]])
    return _checked(data, P, "energy blkdiag(K, M) of the physical coordinates", tols, null_dim)


def _checked(data: StateSpaceData, P: np.ndarray, what: str, tols: Mapping[str, float],
             null_dim: int) -> Outcome | None:
    """``P`` polished (``P B = C'`` on the null space of ``D + D'``, to rounding) and checked as a PR
    certificate (with ``D + D' >= 0`` the KYP matrix is ``blkdiag(P A + A' P, -(D + D'))``); None when the
    check fails."""
    P = polish_equality(P, data, null_dim)       # the least squares (or a computed M^-1) leaves ~1e-11
    ok, margins, info = check_certificate(data, P, False, null_dim, tols)
    if not ok:
        return None
    ev: dict[str, Any] = {k: v for k, v in info.items() if k != "failures"}
    ev.update({"reason": "pr", "null_dim": null_dim, "certificate": what})
    return Outcome(Verdict.CERTIFIED, P=P, margins=margins, evidence=ev,
                   solver={"name": "energy", "status": "verified"})
