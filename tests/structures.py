"""Test models for issue 22: FE-like collocated beams and interconnections of passive systems with repeated poles.

* :func:`fe_beam`: a cantilevered Euler-Bernoulli beam of ``N`` Hermite-cubic
  finite elements (``4 N`` states), a force at the tip and the collocated
  tip velocity as output, ``D = 0``, modal damping ratio ``zeta`` (down to
  ``1e-7``) on every mode; in physical coordinates ``[q; q']`` or in modal
  coordinates ``[eta_k; eta_k']``. Its eigenfrequencies span more than three
  decades for ``N >= 20``. PR (the energy is a storage function), not SPR
  (``G(0) = 0``: a zero at DC).
* :func:`series`, :func:`parallel`, :func:`feedback`: python-control
  interconnections of passive systems whose repeated poles make the modal
  basis nearly singular.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

__all__ = ["fe_beam", "beam_matrices", "series_of_passive", "seeded_chain", "ISSUE_SERIES_NUM", "ISSUE_SERIES_DEN"]

#: The series connection of the issue: ``G = P2 * P1`` with ``P1, P2`` the ``rac_P1``, ``rac_P2`` models.
ISSUE_SERIES_NUM = [5.0, 8.0, 29.0, 16.5, 5.3, 0.1]
ISSUE_SERIES_DEN = [1.0, 4.0, 8.0, 12.0, 11.0, 4.0]


def beam_matrices(n_elements: int, *, length: float = 1.0, EI: float = 1.0, rhoA: float = 1.0
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Consistent mass and stiffness matrices of a cantilever (clamped at ``x = 0``), DOFs ``(w, theta)`` per node."""
    N = int(n_elements)
    h = length / N
    ke = EI / h ** 3 * np.array([[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                                 [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]])
    me = rhoA * h / 420 * np.array([[156, 22 * h, 54, -13 * h], [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                                    [54, 13 * h, 156, -22 * h], [-13 * h, -3 * h * h, -22 * h, 4 * h * h]])
    nd = 2 * (N + 1)
    K = np.zeros((nd, nd))
    M = np.zeros((nd, nd))
    for e in range(N):
        sl = slice(2 * e, 2 * e + 4)
        K[sl, sl] += ke
        M[sl, sl] += me
    return M[2:, 2:], K[2:, 2:]          # clamp node 0


def fe_beam(n_states: int, *, zeta: float = 1e-7, coords: str = "physical", omega1: float = 1.0) -> tuple:
    """The collocated FE beam with ``n_states`` states (a multiple of 4) and modal damping ``zeta``.

    The beam is scaled in time so that its first eigenfrequency is ``omega1``.
    ``coords="physical"``: ``x = [q; q']`` with ``A = [[0, I], [-M^-1 K, -M^-1 C_d]]``,
    ``C_d = M Phi diag(2 zeta omega) Phi' M``; ``coords="modal"``: one
    ``[[0, 1], [-omega_k^2, -2 zeta omega_k]]`` block per mode. Returns
    ``(A, B, C, D)`` and, as a fifth element, the eigenfrequencies.
    """
    if n_states % 4:
        raise ValueError(f"n_states must be a multiple of 4, found {n_states}")
    M, K = beam_matrices(n_states // 4)
    w2, Phi = sla.eigh(K, M)                     # Phi' M Phi = I
    c = omega1 / np.sqrt(w2[0])
    w = np.sqrt(w2) * c
    Kc = K * c * c
    nd = M.shape[0]
    f = np.zeros((nd, 1))
    f[-2] = 1.0                                  # tip force, tip displacement DOF
    if coords == "modal":
        b = Phi.T @ f                            # modal participation
        A = np.zeros((2 * nd, 2 * nd))
        B = np.zeros((2 * nd, 1))
        C = np.zeros((1, 2 * nd))
        for k in range(nd):
            A[2 * k, 2 * k + 1] = 1.0
            A[2 * k + 1, 2 * k] = -w[k] ** 2
            A[2 * k + 1, 2 * k + 1] = -2.0 * zeta * w[k]
            B[2 * k + 1] = b[k]
            C[0, 2 * k + 1] = b[k, 0]
        return A, B, C, np.zeros((1, 1)), w
    if coords != "physical":
        raise ValueError(f"coords must be 'physical' or 'modal', found {coords!r}")
    MPhi = M @ Phi
    Cd = MPhi @ np.diag(2.0 * zeta * w) @ MPhi.T
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((nd, nd)), np.eye(nd)], [-Mi @ Kc, -Mi @ Cd]])
    B = np.vstack([np.zeros((nd, 1)), Mi @ f])
    C = np.hstack([np.zeros((1, nd)), f.T])
    return A, B, C, np.zeros((1, 1)), w


def series_of_passive(kind: str = "series"):
    """python-control interconnections of the passive ``rac_P1`` and ``rac_P2`` (RobustAndOptimalControl.jl).

    ``P1 = (5 s^2 + 3 s + 1) / (s + 1)^2`` has a double pole at ``-1``; the
    ``"series"`` ``P2 * P1`` (the issue's case, not PR: ``Re G(j w) < 0`` near
    ``w = 0.64``), ``"series21"`` ``P1 * P2``, ``"parallel"`` ``P1 + P2`` and
    ``"feedback"`` ``feedback(P1, P2)`` (SPR: a negative feedback of passive
    systems), and ``"series11"`` ``P1 * P1`` (a quadruple pole, not PR).
    """
    from pathlib import Path

    import control

    data = Path(__file__).parent / "data" / "real_systems"
    P1, P2 = (control.ss(*(np.load(data / f"rac_{k}.npz")[x] for x in "ABCD")) for k in ("P1", "P2"))
    return {"series": lambda: P2 * P1, "series21": lambda: P1 * P2, "parallel": lambda: P1 + P2,
            "feedback": lambda: control.feedback(P1, P2), "series11": lambda: P1 * P1}[kind]()


def seeded_chain(seed: int) -> tuple[dict, tuple, tuple]:
    """A seeded mass-spring-damper chain with velocity output, in physical and in dense coordinates.

    1 to 11 masses, 1 or 2 inputs (force and collocated velocity at distinct masses), grounded (30 %) or free,
    light or moderate damping. ``G = s F' (M s^2 + C_d s + K)^-1 F`` is PR by construction; a free chain's
    realization is not (its rigid-body position is unobservable: a Jordan block at 0). Returns ``info``
    (``masses``, ``m``, ``ground``, ``coords``: the coordinates this seed draws for a benchmark), the physical
    ``(A, B, C, D)`` and the same moved by a dense similarity ``T = randn + 2 I``.
    """
    rng = np.random.default_rng(seed)
    N, m = int(rng.integers(2, 12)), int(rng.integers(1, 3))
    mass, k = rng.uniform(0.5, 2, N), rng.uniform(0.5, 5, N - 1)
    c = rng.uniform(0, 0.3, N - 1) * rng.choice([1e-3, 1.0])
    K, Cd = np.zeros((N, N)), np.zeros((N, N))
    for i in range(N - 1):
        for X, v in ((K, k[i]), (Cd, c[i])):
            X[i, i] += v
            X[i + 1, i + 1] += v
            X[i, i + 1] -= v
            X[i + 1, i] -= v
    ground = bool(rng.random() < 0.3)
    if ground:
        K[0, 0] += 1.0
    Mi = np.diag(1 / mass)
    F = np.zeros((N, m))
    F[rng.choice(N, m, replace=False), range(m)] = 1.0
    A = np.block([[np.zeros((N, N)), np.eye(N)], [-Mi @ K, -Mi @ Cd]])
    B, C = np.vstack([np.zeros((N, m)), Mi @ F]), np.hstack([np.zeros((m, N)), F.T])
    phys = (A, B, C, np.zeros((m, m)))
    coords = str(rng.choice(["physical", "dense"]))
    T = rng.standard_normal((2 * N, 2 * N)) + 2 * np.eye(2 * N)
    Ti = np.linalg.inv(T)
    dense = (Ti @ A @ T, Ti @ B, C @ T, phys[3])
    return {"masses": N, "m": m, "ground": ground, "coords": coords}, phys, dense
