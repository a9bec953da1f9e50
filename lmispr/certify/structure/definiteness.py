"""Sparse definiteness tests with a rounding-error bound: ``A > 0``, ``A >= -s`` and indefiniteness witnesses.

SciPy has no sparse Cholesky factorization (and scikit-sparse does not build
from PyPI here), so the test is a sparse LU factorization without pivoting
under a symmetric permutation, which in exact arithmetic *is* the ``L D L'``
factorization:

1. Jacobi scaling ``H = S A S``, ``S = diag(A)^-1/2`` (unit diagonal;
   definiteness is invariant under congruence).
2. A symmetric fill-reducing ordering ``p`` (nested dissection, see
   :mod:`lmispr.sparse_factor`) and the exact fill of its factor are
   computed first; when the memory estimate exceeds the budget the test is
   undecided (``holds=None``, the reason names the estimate and the budget)
   and nothing is allocated. Then ``scipy.sparse.linalg.splu(X[p][:, p],
   permc_spec="NATURAL", diag_pivot_thresh=0, options={"SymmetricMode":
   True})`` with ``X = H - tau I``. The row and column permutations must be
   equal (checked; otherwise the test is undecided), so ``Pr X Pr' = L U``
   with unit lower triangular ``L``.
3. Let ``d = diag(U)`` and ``A~ = L diag(d) L'`` (the exact product of the
   computed factors). When every ``d_i > 0``, ``A~ > 0`` exactly (a
   congruence of a positive diagonal). The computed factors satisfy ``LU
   = X + E`` with ``|E| <= gamma_k |L||U|`` (Higham, Thm 9.3; ``k`` is the
   longest inner product, bounded by the largest row count of ``L``), so
   ``||X - A~||_2 <= delta := gamma_k || |L||U| ||_2 + || |L| |U - d L'| ||_2``
   (the second term is the computed asymmetry of the factors, with the
   rounding of forming it). Both norms are bounded by ``sqrt(||.||_1
   ||.||_inf)`` of nonnegative matrices, computed with matrix-vector
   products (never a dense matrix).
4. Hence ``lambda_min(H) >= tau - delta``: ``H > 0`` (so ``A > 0``) when
   ``tau > delta``; with ``tau = -s`` the test proves ``H >= -(s + delta)``,
   i.e. ``A + (s + delta) diag(A) >= 0``.
5. A pivot ``d_i <= 0`` gives the candidate ``z = Pr' L^-T e_i`` with ``z'
   A~ z = d_i``; ``z' A z`` is then evaluated directly with its own
   rounding bound ``gamma_{k} |z|'|A||z|``: a decisively negative value is
   a witness that ``A`` is not positive semidefinite.

The strict test uses two factorizations (``tau = 0`` for ``delta``, then
``tau = 4 delta``); the shift makes the strict test conservative: a matrix
whose smallest scaled eigenvalue is below about ``4 delta`` (for example
the stiffness of a slender beam of 10^4 elements, scaled condition ~1e15)
is undecided, never wrongly certified.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu, spsolve_triangular

from ...sparse_factor import FactorMemoryError, FactorPlan, plan_factor

__all__ = ["DefinitenessTest", "check_definite", "check_semidefinite", "ORDERINGS", "LEGACY_ORDERINGS",
           "DEFINITE_BYTES_PER_FILL"]

_U = np.finfo(float).eps / 2
#: The symmetric orderings: the first is used by the certifier, the second by ``verify()`` (an independent
#: factorization). ``"nd"`` is METIS nested dissection (``pymetis``, extra ``[mesh]``; without it the
#: level-set dissection from vertex 0), ``"nd2"`` METIS on seeded relabelled vertices (without it the own level-set
#: dissection from a seeded vertex; :func:`lmispr.sparse_factor.fill_ordering`); on slender structures RCM and
#: its reverse. Both fills are counted exactly before the factorization. The own level-set dissection fills
#: about twice as much as METIS on the 10^5-DOF plate (D: 24.2 M against 11.3 M), which put verify() over the
#: budget: so the second ordering is METIS on relabelled vertices when METIS is there.
#: On ``fe_plate(40)``'s K: nnz(L) 0.42 M (nd) and 0.71 M (levelset) against 1.43 M (MMD_AT_PLUS_A).
#: SuperLU's own orderings (``LEGACY_ORDERINGS``) are still accepted; their fill is not known in advance,
#: so their estimate is the ``"nd"`` fill times ``LEGACY_FILL_MARGIN`` (a heuristic, not a bound). Any ordering
#: is sound: the factorization is accepted only when its row and column permutations agree (a congruence).
ORDERINGS = ("nd", "nd2")
LEGACY_ORDERINGS = ("MMD_AT_PLUS_A", "MMD_ATA", "COLAMD", "NATURAL")
LEGACY_FILL_MARGIN = 4.0

#: Peak bytes per entry of ``L`` of one definiteness test (the factorization, the copies of ``L`` and ``U`` and
#: the nonnegative products of the rounding bound), measured in a subprocess (``benchmarks/fe_memory.py``).
DEFINITE_BYTES_PER_FILL = 280.0


@dataclass(frozen=True)
class DefinitenessTest:
    """The outcome of :func:`check_definite` or :func:`check_semidefinite`.

    Attributes
    ----------
    name : str
        The matrix tested (``"M"``, ``"K"``, ...).
    kind : str
        ``"positive_definite"`` or ``"semidefinite"`` (with ``slack``).
    holds : bool or None
        True: proved (``lambda_min(H) >= margin > 0``, or ``>= -(slack +
        delta)``); False: refuted by the witness ``z`` (``z' A z < 0``
        beyond its rounding bound, or a nonpositive diagonal for
        ``"positive_definite"``); None: undecided.
    margin : float
        The proved lower bound on ``lambda_min`` of the scaled matrix
        ``H = S A S`` (negative for a semidefinite test: ``-(slack +
        delta)``); nan when not proved.
    delta : float
        The rounding bound of step 3 of the module docstring.
    shift : float
        ``tau`` of the deciding factorization.
    min_pivot : float
        Smallest pivot of the deciding factorization (scaled).
    witness : numpy.ndarray or None
        The vector ``z`` when refuted.
    witness_value, witness_bound : float
        ``z' A z`` and its rounding bound.
    ordering : str
        The SuperLU ordering used.
    factor_nnz : int
        Stored entries of ``L + U``.
    seconds : float
    reason : str
    """

    name: str
    kind: str
    holds: bool | None
    margin: float = float("nan")
    delta: float = float("nan")
    shift: float = 0.0
    min_pivot: float = float("nan")
    witness: np.ndarray | None = field(default=None, repr=False)
    witness_value: float = float("nan")
    witness_bound: float = float("nan")
    ordering: str = ORDERINGS[0]
    factor_nnz: int = 0
    seconds: float = 0.0
    reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able summary (without the witness vector)."""
        return {"name": self.name, "kind": self.kind, "holds": self.holds, "margin": self.margin,
                "delta": self.delta, "shift": self.shift, "min_pivot": self.min_pivot,
                "witness_value": self.witness_value, "witness_bound": self.witness_bound,
                "ordering": self.ordering, "factor_nnz": self.factor_nnz, "seconds": self.seconds,
                "reason": self.reason}


def _csc(A: Any) -> sp.csc_matrix:
    return sp.csc_matrix(A, dtype=float)


def _norm2_bound(L_abs: sp.spmatrix, Y_abs: sp.spmatrix) -> float:
    """An upper bound on ``|| L_abs Y_abs ||_2`` for nonnegative sparse matrices (via ``sqrt(||.||_1 ||.||_inf)``)."""
    n = Y_abs.shape[1]
    ones_c = np.ones(n)
    ones_r = np.ones(L_abs.shape[0])
    ninf = float(np.max(L_abs @ (Y_abs @ ones_c))) if n else 0.0
    n1 = float(np.max((ones_r @ L_abs) @ Y_abs)) if n else 0.0
    k = max(int(np.diff(L_abs.tocsr().indptr).max(initial=1)), 1)
    return float(np.sqrt(max(ninf, 0.0) * max(n1, 0.0))) * (1.0 + 4 * (k + 2) * _U)


def _plan(H: sp.csc_matrix, ordering: str, name: str, budget: float | None
          ) -> tuple[FactorPlan | None, sp.csc_matrix, str, str]:
    """``(plan, X, permc_spec, refusal)``: the ordering and the estimate, and the matrix SuperLU gets."""
    legacy = ordering in LEGACY_ORDERINGS
    if not legacy and ordering not in ORDERINGS:
        raise ValueError(f"ordering must be one of {ORDERINGS + LEGACY_ORDERINGS}, found {ordering!r}")
    plan = plan_factor(H, name, ordering="nd" if legacy else ordering, budget=budget)
    est = DEFINITE_BYTES_PER_FILL * plan.nnz_l * (LEGACY_FILL_MARGIN if legacy else 1.0) + 48.0 * plan.nnz_a
    plan = replace(plan, bytes=float(est))
    if not plan.fits:
        return plan, H, "", f"not attempted: {FactorMemoryError(name, plan.bytes, plan.budget, plan.describe())}"
    if legacy:
        return plan, H, ordering, ""
    p = plan.perm
    return plan, H[p][:, p].tocsc(), "NATURAL", ""


def _factor(H: sp.csc_matrix, tau: float, ordering: str) -> tuple[Any, str]:
    X = (H - tau * sp.identity(H.shape[0], format="csc")).tocsc() if tau != 0.0 else H
    try:
        lu = splu(X, permc_spec=ordering, diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    except RuntimeError as exc:                                     # exactly singular pivot
        return None, f"factorization failed ({exc})"
    except MemoryError as exc:                                      # missed by the estimate: undecided, no abort
        return None, f"factorization ran out of memory ({exc})"
    if not np.array_equal(lu.perm_r, lu.perm_c):
        return None, "the factorization pivoted off the diagonal (row and column permutations differ)"
    return lu, ""


def _delta(lu: Any) -> tuple[float, float, int]:
    """``(delta, min_pivot, nnz)`` of step 3."""
    L = lu.L.tocsc()
    U = lu.U.tocsc()
    d = U.diagonal()
    La = abs(L)
    Ua = abs(U)
    k = int(np.diff(L.tocsr().indptr).max(initial=1)) + 2
    gam = k * _U / (1 - k * _U)
    t1 = gam * _norm2_bound(La, Ua)
    DLt = sp.diags(d) @ L.T
    W = abs(U - DLt) + _U * abs(DLt)
    t2 = _norm2_bound(La, W.tocsc())
    return t1 + t2, float(d.min()) if d.size else float("nan"), int(L.nnz + U.nnz)


def _scaling(A: sp.csc_matrix) -> tuple[np.ndarray, sp.csc_matrix, float]:
    """``(s, H, scale_delta)``: ``H = diag(s) A diag(s)`` with unit diagonal where ``diag(A) > 0``."""
    dg = A.diagonal()
    s = np.where(dg > 0, 1.0 / np.sqrt(np.where(dg > 0, dg, 1.0)), 1.0)
    S = sp.diags(s)
    H = (S @ A @ S).tocsc()
    # the scaled entries carry a relative rounding of about 3u: a perturbation of norm <= 3u || |H| ||_2
    Ha = abs(H)
    one = np.ones(H.shape[0])
    nrm = float(np.max(Ha @ one)) if H.shape[0] else 0.0
    return s, H, 4 * _U * nrm


def _witness(A: sp.csc_matrix, s: np.ndarray, lu: Any, name: str, plan: FactorPlan | None, spec: str
             ) -> tuple[np.ndarray | None, float, float]:
    """``(z, z'Az, bound)`` from the most negative pivot (``z`` in the original coordinates)."""
    d = lu.U.diagonal()
    i = int(np.argmin(d))
    n = A.shape[0]
    e = np.zeros(n)
    e[i] = 1.0
    try:
        x = spsolve_triangular(lu.L.T.tocsr(), e, lower=False, unit_diagonal=True)
    except Exception:  # noqa: BLE001 - a singular or ill-formed factor gives no witness
        return None, float("nan"), float("nan")
    xp = x[lu.perm_c]          # Pc x (Pr X Pc = L U, Pr = Pc'): back to the scaled coordinates of X
    if spec == "NATURAL" and plan is not None:       # X = H[p][:, p]: back to the coordinates of H
        xo = np.empty_like(xp)
        xo[plan.perm] = xp
        xp = xo
    z = s * xp                 # undo the Jacobi scaling: z' A z = xp' H xp
    return z, *quadratic_form(A, z)


def quadratic_form(A: Any, z: np.ndarray) -> tuple[float, float]:
    """``z' A z`` and a bound on its rounding error, ``gamma_{k+2} |z|' |A| |z|``.

    Examples
    --------
    >>> import numpy as np, scipy.sparse as sp
    >>> v, b = quadratic_form(sp.csc_matrix([[1.0, 2.0], [2.0, 1.0]]), np.array([1.0, -1.0]))
    >>> v, bool(0 < b < 1e-14)
    (-2.0, True)
    """
    A = _csc(A)
    za = np.abs(z)
    k = int(np.diff(A.tocsr().indptr).max(initial=1)) + A.shape[0].bit_length() + 2
    gam = k * _U / (1 - k * _U)
    return float(z @ (A @ z)), float(gam * (za @ (abs(A) @ za)))


def check_definite(A: Any, name: str, *, ordering: str = ORDERINGS[0], extra_delta: float = 0.0,
                   memory_budget: float | None = None) -> DefinitenessTest:
    """Decide ``A > 0`` for a symmetric (sparse or dense) matrix, with a rounding bound.

    See the module docstring. Never forms a dense matrix. ``extra_delta``
    is added to the rounding bound (in the scaled coordinates): a known
    bound on ``||S (A - A_exact) S||_2`` when ``A`` is a rounded version of
    the matrix to be tested (e.g. ``fl(K + B Kp B')``). ``memory_budget``
    (bytes; default :func:`lmispr.sparse_factor.factor_budget`, a quarter of
    the physical memory or ``LMISPR_FACTOR_MEMORY_GB``) bounds the estimated memory of the factorization: over
    it, the test is undecided with the estimate in the reason, before any
    allocation. An undecided result
    can be decided for the stored data by
    :func:`lmispr.certify.structure.extended.check_definite_extended`.

    Examples
    --------
    >>> import scipy.sparse as sp
    >>> T = sp.diags([[-1.0] * 99, [2.0] * 100, [-1.0] * 99], [-1, 0, 1])
    >>> t = check_definite(T, "T")
    >>> t.holds, bool(t.margin > 0)
    (True, True)
    >>> check_definite(T - 0.1 * sp.identity(100), "T").holds
    False
    """
    t0 = time.perf_counter()
    A = _csc(A)
    dg = A.diagonal()
    if A.shape[0] == 0:
        return DefinitenessTest(name, "positive_definite", True, margin=np.inf, reason="empty")
    if not (dg > 0).all():
        i = int(np.argmin(dg))
        z = np.zeros(A.shape[0])
        z[i] = 1.0
        return DefinitenessTest(name, "positive_definite", False, witness=z, witness_value=float(dg[i]),
                                witness_bound=0.0, seconds=time.perf_counter() - t0,
                                reason=f"diagonal entry {name}[{i}, {i}] = {dg[i]:.6g} <= 0")
    s, H, dsc = _scaling(A)
    plan, X, spec, why = _plan(H, ordering, name, memory_budget)
    lu, why = (None, why) if why else _factor(X, 0.0, spec)
    if lu is None:
        return DefinitenessTest(name, "positive_definite", None, ordering=ordering,
                                seconds=time.perf_counter() - t0, reason=why)
    delta0, p0, nnz = _delta(lu)
    delta0 += dsc + float(extra_delta)
    if not p0 > 0:
        z, v, b = _witness(A, s, lu, name, plan, spec)
        if z is not None and v < -b:
            return DefinitenessTest(name, "positive_definite", False, delta=delta0, min_pivot=p0, witness=z,
                                    witness_value=v, witness_bound=b, ordering=ordering, factor_nnz=nnz,
                                    seconds=time.perf_counter() - t0,
                                    reason=f"z' {name} z = {v:.6g} < 0 (rounding bound {b:.3g})")
        return DefinitenessTest(name, "positive_definite", None, delta=delta0, min_pivot=p0, ordering=ordering,
                                factor_nnz=nnz, seconds=time.perf_counter() - t0,
                                reason=f"a pivot {p0:.3g} <= 0 but no decisive witness (|z' {name} z| within its "
                                       f"rounding bound): singular or semidefinite to rounding")
    tau = 4.0 * delta0
    del lu                                          # not needed any more: the shifted factorization replaces it
    if tau >= 0.5:
        return DefinitenessTest(name, "positive_definite", None, delta=delta0, min_pivot=p0, ordering=ordering,
                                factor_nnz=nnz, seconds=time.perf_counter() - t0,
                                reason=f"rounding bound {delta0:.3g} too large for a shifted test")
    lu1, why = _factor(X, tau, spec)
    if lu1 is None:
        return DefinitenessTest(name, "positive_definite", None, delta=delta0, shift=tau, ordering=ordering,
                                factor_nnz=nnz, seconds=time.perf_counter() - t0, reason=why)
    delta1, p1, nnz1 = _delta(lu1)
    delta1 += dsc + 2 * _U * tau + float(extra_delta)
    if p1 > 0 and tau > delta1:
        return DefinitenessTest(name, "positive_definite", True, margin=tau - delta1, delta=delta1, shift=tau,
                                min_pivot=p1, ordering=ordering, factor_nnz=nnz1, seconds=time.perf_counter() - t0,
                                reason=f"scaled lambda_min >= {tau - delta1:.3g}")
    return DefinitenessTest(name, "positive_definite", None, delta=delta1, shift=tau, min_pivot=p1,
                            ordering=ordering, factor_nnz=nnz1, seconds=time.perf_counter() - t0,
                            reason=f"the shifted factorization (tau = {tau:.3g}) has pivot {p1:.3g}: the scaled "
                                   f"smallest eigenvalue is below the resolution {tau:.3g} of double precision")


def check_semidefinite(A: Any, name: str, slack: float, *, ordering: str = ORDERINGS[0],
                       memory_budget: float | None = None) -> DefinitenessTest:
    """Prove ``S A S >= -(slack + delta) I`` (``S = diag(A)^-1/2``), or refute ``A >= 0`` with a witness.

    ``holds`` is True when the factorization of ``H + slack I`` has positive
    pivots and ``delta <= slack`` (so the proved bound is at most ``2
    slack``); the zero matrix is semidefinite. ``memory_budget`` as in
    :func:`check_definite`.

    Examples
    --------
    >>> import scipy.sparse as sp
    >>> L = sp.diags([[-1.0] * 9, [1.0] + [2.0] * 8 + [1.0], [-1.0] * 9], [-1, 0, 1])   # a free chain: singular
    >>> t = check_semidefinite(L, "K", 1e-7)
    >>> t.holds, bool(-2e-7 <= t.margin < 0)
    (True, True)
    >>> check_semidefinite(L - 0.01 * sp.identity(10), "K", 1e-7).holds
    False
    """
    t0 = time.perf_counter()
    A = _csc(A)
    n = A.shape[0]
    if n == 0 or A.nnz == 0 or not np.any(A.data):
        return DefinitenessTest(name, "semidefinite", True, margin=0.0, delta=0.0, reason="zero matrix")
    dg = A.diagonal()
    if (dg < 0).any():
        i = int(np.argmin(dg))
        z = np.zeros(n)
        z[i] = 1.0
        return DefinitenessTest(name, "semidefinite", False, witness=z, witness_value=float(dg[i]), witness_bound=0.0,
                                seconds=time.perf_counter() - t0,
                                reason=f"diagonal entry {name}[{i}, {i}] = {dg[i]:.6g} < 0")
    zero = dg == 0
    if zero.any():                                          # a PSD matrix has zero rows where its diagonal is 0
        rows = abs(A)[zero, :]
        if rows.nnz:
            return DefinitenessTest(name, "semidefinite", None, seconds=time.perf_counter() - t0,
                                    reason="a zero diagonal entry with nonzeros in its row (not semidefinite unless "
                                           "the row vanishes)")
        keep = np.flatnonzero(~zero)
        A = A[keep][:, keep].tocsc()
    s, H, dsc = _scaling(A)
    plan, X, spec, why = _plan(H, ordering, name, memory_budget)
    lu, why = (None, why) if why else _factor(X, -float(slack), spec)
    if lu is None:
        return DefinitenessTest(name, "semidefinite", None, shift=-slack, ordering=ordering,
                                seconds=time.perf_counter() - t0, reason=why)
    delta, p, nnz = _delta(lu)
    delta += dsc + 2 * _U * slack
    if p > 0 and delta <= slack:
        return DefinitenessTest(name, "semidefinite", True, margin=-(slack + delta), delta=delta, shift=-slack,
                                min_pivot=p, ordering=ordering, factor_nnz=nnz, seconds=time.perf_counter() - t0,
                                reason=f"scaled lambda_min >= -{slack + delta:.3g}")
    if not p > 0:
        z, v, b = _witness(A, s, lu, name, plan, spec)
        if z is not None and v < -b:
            if zero.any():
                zz = np.zeros(n)
                zz[np.flatnonzero(~zero)] = z
                z = zz
            return DefinitenessTest(name, "semidefinite", False, delta=delta, shift=-slack, min_pivot=p, witness=z,
                                    witness_value=v, witness_bound=b, ordering=ordering, factor_nnz=nnz,
                                    seconds=time.perf_counter() - t0,
                                    reason=f"z' {name} z = {v:.6g} < 0 (rounding bound {b:.3g})")
    return DefinitenessTest(name, "semidefinite", None, delta=delta, shift=-slack, min_pivot=p, ordering=ordering,
                            factor_nnz=nnz, seconds=time.perf_counter() - t0,
                            reason=f"undecided: pivot {p:.3g}, rounding bound {delta:.3g} vs slack {slack:.3g}")
