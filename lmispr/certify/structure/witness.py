"""Refutation witnesses of second-order models from sparse solves: frequencies, undamped and rigid modes.

*Frequency witness.* ``G(j w) = (Cq + j w Cv) Z(w)^-1 B + Dff`` with ``Z(w) =
K - w^2 M + j w D`` is evaluated by one sparse complex LU per frequency
(``scipy.sparse.linalg.splu``) at the modal frequencies of the lowest
``n_modes`` modes (``scipy.sparse.linalg.eigsh`` in shift-invert mode,
``sigma = 0``), at ``w_i (1 +- c zeta_i)`` around each (where the phase of
a non-collocated pair turns) and between consecutive modes. The value is
corrected by the adjoint solve and bounded from the residuals: with ``R =
B - Z X`` and ``S = C^H - Z^H Y`` (``Y`` from ``Z^H Y = C^H``), exactly
``G = C X + Y^H R + S^H Z^-1 R + Dff``; the computed ``C X + Y^H R + Dff``
is returned, and its error is bounded by ``||Y|| e_R + (||S|| + e_S)
||Z^-1|| (||R|| + e_R)`` plus the rounding of the products, where ``e_R
= gamma |Z||X|`` bounds the rounding of forming ``R`` (likewise ``e_S``) and
``||Z^-1||_2`` is estimated by five steps of inverse power iteration on
``Z^-H Z^-1`` and multiplied by 10 (an estimate, not an enclosure: it is
the one non-rigorous ingredient, and it enters only the second-order
term). A
frequency refutes when ``lambda_min + DECISION_FACTOR * bound < -tol * 2
||G||`` (PR) -- the decision rule of :mod:`lmispr.certify.numerics.decisions`.

*Modes on the imaginary axis.* A mass-normalised mode ``phi`` with
``K phi = lambda M phi`` (residual checked) and modal damping ``phi' D_s
phi <= hurwitz_tol * 2 w`` is a pole pair within ``hurwitz_tol`` (damping
ratio) of the imaginary axis -- ``not_hurwitz``, as the dense certifier
decides it; ``lambda <= hurwitz_tol^2 lambda_max`` is a rigid-body mode.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg  # noqa: F401 - sp.linalg.norm
from scipy.sparse.linalg import eigsh

from ...sparse_factor import FactorMemoryError, FactorPlan, budgeted_splu, pencil_plan, shift_invert_operator
from ..numerics.decisions import DECISION_FACTOR

__all__ = ["lowest_modes", "start_vector", "frequency_response", "frequency_witness", "undamped_mode", "recheck_witness"]

_U = np.finfo(float).eps / 2


def start_vector(n: int) -> np.ndarray:
    """The fixed Lanczos start vector of every ``eigsh`` call on a structure (seeded, so reproducible).

    ARPACK's default start vector is random: two calls on the same model then
    give eigenvalues that differ in the last digits and mode shapes of either
    sign, and a non-convex design started from them can converge elsewhere.

    Examples
    --------
    >>> bool(np.array_equal(start_vector(5), start_vector(5)))
    True
    """
    return np.random.default_rng(20111).standard_normal(n)


def lowest_modes(model: Any, k: int, *, sigma: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """``(lam, Phi)``: the ``k`` eigenpairs of ``K phi = lam M phi`` nearest ``sigma``, mass-normalised, sorted.

    Shift-invert Lanczos (``eigsh(K, k, M, sigma=sigma)``, from the fixed
    :func:`start_vector`, so the same model gives the same modes bit for bit);
    a singular ``K - sigma M`` (rigid-body modes at ``sigma = 0``) is retried
    at a small negative shift. Each mode is signed so that its entry of
    largest magnitude is positive. The shift-invert solves use
    :func:`lmispr.sparse_factor.shift_invert_operator` (a nested-dissection
    factorization within the memory budget; over it
    :class:`~lmispr.sparse_factor.FactorMemoryError` is raised before any
    allocation).

    Examples
    --------
    >>> from lmispr.plants import fe_beam
    >>> lam, Phi = lowest_modes(fe_beam(100), 3)
    >>> [round(float(w), 3) for w in np.sqrt(lam)]
    [3.516, 22.034, 61.697]
    """
    K, M = model.sparse("K"), model.sparse("M")
    N = K.shape[0]
    k = int(min(k, N - 1)) if N > 1 else 1
    if N <= 2 * k + 2 or N <= 60:
        import scipy.linalg as sla

        lam, Phi = sla.eigh(K.toarray(), M.toarray(), subset_by_index=[0, k - 1])
    else:
        # OPinv: (K - sigma M)^-1 by a budgeted factorization with a mesh ordering (FactorMemoryError over budget)
        try:
            lam, Phi = eigsh(K, k=k, M=M, sigma=sigma, which="LM", v0=start_vector(N),
                             OPinv=shift_invert_operator(K, M, sigma))
        except (RuntimeError, ValueError):
            scale = float(np.max(K.diagonal())) / float(np.max(M.diagonal()))
            s2 = sigma - 1e-8 * scale
            lam, Phi = eigsh(K, k=k, M=M, sigma=s2, which="LM", v0=start_vector(N),
                             OPinv=shift_invert_operator(K, M, s2))
    order = np.argsort(lam)
    lam, Phi = lam[order], Phi[:, order]
    nrm = np.sqrt(np.einsum("ij,ij->j", Phi, M @ Phi))
    Phi = Phi / nrm
    big = np.argmax(np.abs(Phi), axis=0)
    sign = np.where(Phi[big, np.arange(Phi.shape[1])] < 0, -1.0, 1.0)
    return lam, Phi * sign


def _cw(model: Any, w: float) -> sp.csc_matrix:
    return (model.sparse("Cq") + (1j * w) * model.sparse("Cv")).tocsc()


def _z_plan(model: Any, ordering: str) -> FactorPlan:
    """The plan of ``K - w^2 M + j w D`` (its pattern does not depend on ``w > 0``)."""
    return pencil_plan(model.sparse("K"), model.sparse("M"), model.sparse("D"), ordering=ordering)


def frequency_response(model: Any, w: float, *, ordering: str = "nd", plan: FactorPlan | None = None
                       ) -> tuple[np.ndarray, float]:
    """``(G(j w), bound)``: the response by a sparse LU and the residual-based bound on its 2-norm error.

    The LU is :func:`lmispr.sparse_factor.budgeted_splu` (``ordering``, or
    the given ``plan`` of the pattern): over the memory budget it raises
    :class:`~lmispr.sparse_factor.FactorMemoryError` before allocating.

    Examples
    --------
    >>> from lmispr.plants import SecondOrderModel
    >>> G, b = frequency_response(SecondOrderModel([[1.0]], [[0.0]], [[4.0]], [[1.0]]), 1.0)
    >>> complex(G[0, 0]), bool(b < 1e-14)
    (0.3333333333333333j, True)
    """
    K, M, D = model.sparse("K"), model.sparse("M"), model.sparse("D")
    Z = (K - (w * w) * M + (1j * w) * D).tocsc()
    B = model.dense("B").astype(complex)
    C = _cw(model, w)
    Ch = C.conj().T.toarray()
    lu = budgeted_splu(Z, f"K - w^2 M + j w D at w = {w:.6g}", ordering=ordering, plan=plan)
    X = lu.solve(B)
    Y = lu.solve(Ch, trans="H")                      # the adjoint solve Z^H Y = C^H
    Za = abs(Z)
    kz = int(np.diff(Z.tocsr().indptr).max(initial=1)) + 2
    R = B - Z @ X
    S = Ch - Z.conj().T @ Y
    eR = kz * _U * np.linalg.norm(Za @ np.abs(X), 2)          # rounding of forming R
    eS = kz * _U * np.linalg.norm(Za.T @ np.abs(Y), 2)
    # ||Z^-1||_2 by inverse power iteration on Z^-H Z^-1 (an estimate, times 10)
    rng = np.random.default_rng(0)
    v = rng.standard_normal(Z.shape[0]) + 0j
    v /= np.linalg.norm(v)
    est = 0.0
    for _ in range(5):
        x = lu.solve(v)
        y = lu.solve(x, trans="H")
        est = math.sqrt(max(float(np.linalg.norm(y)), 0.0))
        v = y / max(np.linalg.norm(y), 1e-300)
    zinv = 10.0 * est
    # G = C X + Y^H R + S^H Z^-1 R (exact for the true residuals): the corrected value and its bound
    G = C @ X + Y.conj().T @ R + model.Dff
    kc = int(np.diff(C.tocsr().indptr).max(initial=1)) + B.shape[0].bit_length() + 2
    bound = float(np.linalg.norm(Y, 2) * eR + (np.linalg.norm(S, 2) + eS) * zinv * (np.linalg.norm(R, 2) + eR)
                  + kc * _U * (np.linalg.norm(abs(C) @ np.abs(X), 2) + np.linalg.norm(np.abs(Y).T @ np.abs(R), 2))
                  + _U * np.linalg.norm(model.Dff, 2))
    return np.asarray(G), bound


def _hermitian_min(G: np.ndarray, bound: float) -> tuple[float, float, float]:
    """``(lambda_min(G + G^H), its bound, scale 2 ||G||)``."""
    H = G + G.conj().T
    lam = float(np.linalg.eigvalsh(H)[0])
    m = H.shape[0]
    return lam, 2.0 * bound + 4 * (m + 2) * _U * float(np.linalg.norm(H, 2)), 2.0 * float(np.linalg.norm(G, 2))


def _violates(lam: float, b: float, scale: float, tol: float) -> bool:
    return lam + DECISION_FACTOR * b < -tol * scale


def frequency_witness(model: Any, strict: bool, tols: Mapping[str, float], *, n_modes: int = 20,
                      ordering: str = "nd") -> dict[str, Any]:
    """Search a frequency where ``G + G^H`` is decisively not positive semidefinite (see the module docstring).

    A factorization over the memory budget ends the search: not refuted,
    ``reason = "factorization_over_memory_budget"`` and the estimate in
    ``memory``.

    Returns the evidence: ``refuted`` (bool), and for a witness ``reason =
    "hermitian_part_not_positive_definite"``, ``omega``, ``lambda_min``,
    ``lambda_min_error_bound``, ``scale``, ``frequencies_tried``.
    """
    try:
        return _frequency_witness(model, strict, tols, n_modes, ordering)
    except FactorMemoryError as exc:
        return {"refuted": False, "reason": "factorization_over_memory_budget", "memory": str(exc)}


def _frequency_witness(model: Any, strict: bool, tols: Mapping[str, float], n_modes: int, ordering: str
                       ) -> dict[str, Any]:
    tol = float(tols.get("tol", 1e-9))
    lam, Phi = lowest_modes(model, n_modes)
    plan = _z_plan(model, ordering)
    w = np.sqrt(np.maximum(lam, 0.0))
    Ds = model.sparse("D")
    Ds = (Ds + Ds.T) * 0.5
    zeta = np.einsum("ij,ij->j", Phi, Ds @ Phi) / np.maximum(2 * w, 1e-300)
    cand = []
    for i, (wi, zi) in enumerate(zip(w, zeta)):
        if wi <= 0:
            continue
        z = min(max(zi, 1e-6), 0.3)
        cand += [wi * (1 + c * z) for c in (-3.0, -1.5, -0.5, 0.0, 0.5, 1.5, 3.0)]
        if i + 1 < len(w) and w[i + 1] > 0:
            cand.append(math.sqrt(wi * w[i + 1]))
    cand = sorted(set(float(c) for c in cand if c > 0))
    best: dict[str, Any] = {"refuted": False, "frequencies_tried": len(cand), "modes": int(len(w)),
                            "lowest_frequencies": w[:5].tolist()}
    worst = math.inf
    for c in cand:
        G, b = frequency_response(model, c, plan=plan)
        lm, lb, sc = _hermitian_min(G, b)
        if lm < worst:
            worst = lm
            best.update({"omega_min": c, "lambda_min_found": lm, "lambda_min_bound_found": lb})
        if _violates(lm, lb, sc, tol):
            best.update({"refuted": True, "reason": "hermitian_part_not_positive_definite", "omega": c,
                         "lambda_min": lm, "lambda_min_error_bound": lb, "scale": sc,
                         "bound_kind": "residual-based, ||Z^-1|| estimated by inverse iteration (x10)"})
            return best
    return best


def undamped_mode(model: Any, *, n_modes: int = 20, hurwitz_tol: float = 1e-9) -> dict[str, Any] | None:
    """Evidence of a rigid-body or an undamped mode among the lowest ``n_modes``, or None (also over the memory budget)."""
    try:
        lam, Phi = lowest_modes(model, n_modes)
        lam_max = _lam_max(model)
    except FactorMemoryError:
        return None
    K, M = model.sparse("K"), model.sparse("M")
    Ds = model.sparse("D")
    Ds = (Ds + Ds.T) * 0.5
    knorm, mnorm = float(sp.linalg.norm(K, 1)), float(sp.linalg.norm(M, 1))
    for i in range(len(lam)):
        phi = Phi[:, i]
        res = float(np.linalg.norm(K @ phi - lam[i] * (M @ phi)))
        scale = (knorm + abs(lam[i]) * mnorm) * float(np.linalg.norm(phi))
        if res > 1e-8 * max(scale, 1e-300):
            continue
        if lam[i] <= hurwitz_tol ** 2 * lam_max:
            return {"reason": "not_hurwitz", "mode": "rigid", "mode_index": i, "eigenvalue": float(lam[i]),
                    "lambda_max": lam_max, "residual_rel": res / max(scale, 1e-300), "mode_shape": phi}
        wi = math.sqrt(max(lam[i], 0.0))
        d = float(phi @ (Ds @ phi))
        if d <= hurwitz_tol * 2 * wi:
            return {"reason": "not_hurwitz", "mode": "undamped", "mode_index": i, "omega": wi,
                    "modal_damping": d, "residual_rel": res / max(scale, 1e-300), "mode_shape": phi}
    return None


def _lam_max(model: Any, name: str = "K") -> float:
    """The largest eigenvalue of the pencil ``(X, M)`` for ``X`` = ``K`` (default) or the symmetric part of ``D``."""
    K, M = model.sparse(name), model.sparse("M")
    K = ((K + K.T) * 0.5).tocsc()
    if K.shape[0] <= 60:
        import scipy.linalg as sla

        return float(sla.eigh(K.toarray(), M.toarray(), eigvals_only=True)[-1])
    lu = budgeted_splu(M, "M", diag_pivot_thresh=0.0)
    from scipy.sparse.linalg import LinearOperator

    Minv = LinearOperator(M.shape, matvec=lambda x: lu.solve(np.asarray(x, dtype=float)))
    return float(eigsh(K, k=1, M=M, Minv=Minv, which="LA", return_eigenvectors=False, tol=1e-3,
                       v0=start_vector(K.shape[0]))[0])


def recheck_witness(model: Any, evidence: Mapping[str, Any], strict: bool, tols: Mapping[str, float]) -> bool:
    """Re-check a refutation of :func:`lmispr.certify.structure.energy.certify_second_order` independently."""
    from .definiteness import quadratic_form

    reason = evidence.get("reason")
    tol = float(tols.get("tol", 1e-9))
    if reason == "hermitian_part_singular_at_dc":
        if not model.collocated:
            return False
        S = model.Dff + model.Dff.T
        lam = float(np.linalg.eigvalsh(S)[0])
        b = 4 * (S.shape[0] + 2) * _U * float(np.linalg.norm(S, 2))
        return bool(strict and lam <= b + tol * max(1.0, float(np.abs(model.Dff).max(initial=0.0))))
    if reason == "hermitian_part_not_positive_definite" and "omega" in evidence:
        w = float(evidence["omega"])
        if w == 0.0 and model.collocated:
            S = model.Dff + model.Dff.T
            return float(np.linalg.eigvalsh(S)[0]) < 0
        try:
            G, b = frequency_response(model, w, ordering="nd2")     # another ordering than the search's
        except FactorMemoryError:
            return False
        lm, lb, sc = _hermitian_min(G, b)
        return _violates(lm, lb, sc, tol)
    if reason == "stiffness_indefinite":
        z = evidence.get("witness")
        if z is None:
            return False
        v, b = quadratic_form(model.sparse("K"), np.asarray(z, dtype=float))
        return v < -b
    if reason == "not_hurwitz" and "mode_shape" in evidence:
        phi = np.asarray(evidence["mode_shape"], dtype=float)
        K, M = model.sparse("K"), model.sparse("M")
        mphi = float(phi @ (M @ phi))
        lam = float(phi @ (K @ phi)) / mphi
        res = float(np.linalg.norm(K @ phi - lam * (M @ phi)))
        scale = (float(sp.linalg.norm(K, 1)) + abs(lam) * float(sp.linalg.norm(M, 1))) * float(np.linalg.norm(phi))
        if res > 1e-8 * max(scale, 1e-300):
            return False
        htol = float(tols.get("hurwitz_tol", 1e-9))
        if evidence.get("mode") == "rigid":
            return lam <= htol ** 2 * _lam_max(model)
        Ds = model.sparse("D")
        d = float(phi @ (((Ds + Ds.T) * 0.5) @ phi)) / mphi
        return d <= htol * 2 * math.sqrt(max(lam, 0.0))
    return False
