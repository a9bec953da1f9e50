"""Independent numpy checks: of a KYP certificate, and of a refutation witness.

The check :func:`check_kyp_certificate` is independent of how ``P`` was
found. It tests definiteness after a symmetric diagonal (Jacobi) scaling,
which leaves the signs of the eigenvalues unchanged and makes the margins
invariant under diagonal state scalings, and it adds to every threshold a
bound on the rounding error of forming the matrix being tested.
:func:`check_refutation` recomputes the witness of a refutation from the
realization.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Mapping

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from ...systems import StateSpaceData, symmetrize
from ..numerics.analysis import _EPS, _setup
from ..numerics.conditions import _spr_necessary, necessary_conditions
from ..numerics.decisions import DECISION_FACTOR, EPS, decide, gamma, norm_bound
from ..numerics.markov import cb_symmetry
from ..numerics.realization import hidden_mode_test
from ..numerics.reduction import feedthrough_split
from ..numerics.sweep import frequency_verdict
from ..numerics.working import similarity_residuals, similarity_tolerance, working_realization

__all__ = [
    "KYPCheck",
    "check_kyp_certificate",
    "check_refutation",
    "check_certificate",
    "cb_uncertainty",
]


@dataclass(frozen=True)
class KYPCheck:
    """The outcome of :func:`check_kyp_certificate`.

    Attributes
    ----------
    ok : bool
        Whether every condition holds.
    margins : dict
        The measured margins (see :func:`check_kyp_certificate`).
    failures : tuple of str
        A message per failed condition.
    """

    ok: bool
    margins: Mapping[str, float]
    failures: tuple[str, ...] = ()


def _norm_bound(M: np.ndarray) -> float:
    """``sqrt(||M||_1 ||M||_inf)``, an upper bound of ``||M||_2`` that costs ``O(n^2)``."""
    if M.size == 0:
        return 0.0
    aM = np.abs(M)
    return float(np.sqrt(aM.sum(axis=0).max() * aM.sum(axis=1).max()))


def _jacobi_min_eig(M: np.ndarray, Mag: np.ndarray) -> tuple[float, float, float]:
    """``(lambda_min, norm, floor)`` of ``S M S`` with ``S = diag(M)^-1/2``.

    ``floor`` bounds the rounding error of the scaled matrix given the
    elementwise magnitude ``Mag`` of the summed terms.
    """
    d = np.diag(M).copy()
    if np.any(d <= 0) or not np.all(np.isfinite(M)):
        return -np.inf, 1.0, 0.0
    s = 1.0 / np.sqrt(d)
    Ms = s[:, None] * M * s[None, :]
    Mags = s[:, None] * Mag * s[None, :]
    nrm = max(_norm_bound(Mags), 1e-300)
    lam = float(np.linalg.eigvalsh(symmetrize(Ms))[0])
    floor = 4.0 * (M.shape[0] + 2) * _EPS * nrm
    return lam, nrm, floor


def _fractions(M: np.ndarray) -> list[list[Fraction]]:
    return [[Fraction(float(x)) for x in row] for row in np.asarray(M, dtype=float)]


def _exact_matmul(X: list[list[Fraction]], Y: list[list[Fraction]]) -> list[list[Fraction]]:
    Yt = list(zip(*Y))
    return [[sum((a * b for a, b in zip(row, col)), Fraction(0)) for col in Yt] for row in X]


def _exact_positive_definite(M: list[list[Fraction]]) -> bool:
    """Sylvester's criterion by symmetric elimination in exact rational arithmetic."""
    n = len(M)
    W = [row[:] for row in M]
    for k in range(n):
        piv = W[k][k]
        if piv <= 0:
            return False
        rk = W[k]
        for i in range(k + 1, n):
            f = W[i][k] / piv
            if f:
                ri = W[i]
                for j in range(k + 1, n):
                    ri[j] -= f * rk[j]
    return True


def _exact_strict_check(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, P: np.ndarray,
                        full_null: bool) -> bool:
    """Exact (rational) check of the strict certificate when D + D' is 0 or definite.

    The floats of the data and of ``P`` are exact rationals, so this decides
    definiteness without rounding. With ``full_null`` (all of ``D + D'``
    treated as zero) it checks ``P > 0``, ``-(PA + A'P) > 0`` and
    ``B'PB > 0`` (the equality ``PB = C'`` is checked to ``eq_rtol`` in
    floating point by the caller); otherwise ``P > 0`` and ``-M(P) > 0`` for
    the full KYP matrix.
    """
    n, m = A.shape[0], B.shape[1]
    Pf, Af, Bf = _fractions(P), _fractions(A), _fractions(B)
    if not _exact_positive_definite(Pf):
        return False
    PA = _exact_matmul(Pf, Af)
    negL = [[-(PA[i][j] + PA[j][i]) for j in range(n)] for i in range(n)]
    if full_null:
        if not _exact_positive_definite(negL):
            return False
        PB = _exact_matmul(Pf, Bf)
        Bt = [list(r) for r in zip(*Bf)]
        return _exact_positive_definite(_exact_matmul(Bt, PB))
    Cf, Df = _fractions(C), _fractions(D)
    PB = _exact_matmul(Pf, Bf)
    E = [[PB[i][j] - Cf[j][i] for j in range(m)] for i in range(n)]
    R = [[Df[i][j] + Df[j][i] for j in range(m)] for i in range(m)]
    M = [negL[i] + [-E[i][j] for j in range(m)] for i in range(n)]
    M += [[-E[j][i] for j in range(n)] + R[i] for i in range(m)]
    return _exact_positive_definite(M)


def check_kyp_certificate(A: Any, B: Any, C: Any, D: Any, P: Any, *, strict: bool = True,
                          null_dim: int | None = None, rtol: float = 0.0, eq_rtol: float = 1e-9,
                          pr_rtol: float = 1e-7, feedthrough_tol: float = 1e-12,
                          exact_max_size: int = 24, rigorous_max_states: int | None = None,
                          diagnostics: bool = True) -> KYPCheck:
    """Independent numpy check of a KYP certificate ``P`` (see the module docstring).

    Parameters
    ----------
    A, B, C, D : array_like
        The realization.
    P : array_like
        The candidate certificate, ``n x n``.
    strict : bool
        Check the strict SPR certificate (default) or the non-strict PR one.
    null_dim : int, optional
        The dimension of the null space of ``D + D'`` used by the certificate
        (default: from ``feedthrough_tol``).
    rtol : float
        Required relative definiteness margin (default 0), on top of the
        rounding-error floor: each definiteness test must exceed
        ``4 (N + 2) eps`` times the norm of the scaled magnitude matrix of the
        terms summed to form the tested matrix (a bound on the rounding error
        of forming it and of ``eigvalsh``).
    eq_rtol : float
        Allowed relative residual of the equality ``(P B - C') W2 = 0``
        (default 1e-9), measured after the Jacobi scaling of ``P``. The
        certificate is then exact for the realization with ``C`` replaced by
        ``C + (P B - C')'`` on those directions.
    pr_rtol : float
        Non-strict only: allowed relative positive eigenvalue of the scaled
        KYP matrix (default 1e-7).
    feedthrough_tol : float
        Relative threshold for the null space of ``D + D'`` when ``null_dim``
        is not given.
    exact_max_size : int
        Strict check only: when a definiteness test meets the ``rtol`` margin
        but not the rounding floor (an ill-conditioned realization), and
        ``D + D'`` is zero or definite, definiteness is decided exactly in
        rational arithmetic if ``n + m <= exact_max_size`` (default 24);
        ``margins["exact"]`` is then True.
    rigorous_max_states : int, optional
        Strict check only: when the failures are of the rounding floor only
        and the rational check is too large (or for ``n + m`` above
        ``exact_max_size``), and python-flint is installed, definiteness is
        decided in ball arithmetic by
        :func:`lmispr.certify.checks.rigorous.rigorous_kyp_check` up to this
        many states (default ``RIGOROUS_CHECK_MAX_STATES`` = 200, 0 switches it
        off); a proof passes the check with ``margins["rigorous"]`` True.
        Without python-flint the floor decides, as before.
    diagnostics : bool
        Compute the margins that are reported but decide nothing
        (``P_min_eig_rel``, ``lyapunov_min_eig_rel``,
        ``kyp_block_min_eig_rel``; default True). False gives the same
        ``ok`` and ``failures`` at two symmetric eigenvalue problems less.

    Returns
    -------
    KYPCheck
        ``margins`` holds ``P_min_eig_rel`` (``lambda_min(P) / ||P||``),
        ``P_min_eig_scaled``, ``lyapunov_min_eig_rel``
        (``lambda_min(-(PA + A'P)) / (||P|| ||A||)``, with the bound
        ``sqrt(||A||_1 ||A||_inf)`` for ``||A||``), ``PB_residual_rel``
        (``||(PB - C') W2|| / ||C||``), ``PB_residual_scaled``,
        ``kyp_min_eig_scaled`` (strict; the decisive margin: the smallest
        eigenvalue of the Jacobi-scaled negative KYP matrix, relative to the
        same bound on the norm of its scaled magnitude matrix) or
        ``kyp_max_eig_scaled`` (non-strict), and, when ``D != 0``,
        ``kyp_block_min_eig_rel`` (``lambda_min(-M(P)) / ||M(P)||``, which is
        positive only when ``D + D' > 0``).

    Examples
    --------
    >>> import numpy as np
    >>> chk = check_kyp_certificate([[-1.0]], [[1.0]], [[2.0]], [[0.0]], [[2.0]])
    >>> chk.ok, round(chk.margins["kyp_min_eig_scaled"], 6)
    (True, 1.0)
    >>> check_kyp_certificate([[-1.0]], [[1.0]], [[2.0]], [[0.0]], [[1.0]]).ok
    False
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    C = np.asarray(C, dtype=float)
    D = np.asarray(D, dtype=float)
    n, m = A.shape[0], B.shape[1]
    t = _Tally()
    split = feedthrough_split(D, null_dim, tol=feedthrough_tol)
    k = split.null_dim
    _check_feedthrough(t, D, split, strict, rtol, pr_rtol, static=(n == 0))
    if n == 0:
        return t.result()
    checked = _checked_P(t, P, n, rtol, diagnostics)
    if isinstance(checked, KYPCheck):
        return checked
    Ps, nP, Pm = checked
    blocks = _KYPBlocks.build(A, B, C, D, Ps, split)
    if diagnostics:
        t.margins["lyapunov_min_eig_rel"] = blocks.lyapunov_margin(A, nP)
    if k:
        _check_equality(t, blocks, B, C, split.W2, eq_rtol)
    else:
        t.margins["PB_residual_rel"] = float(np.linalg.norm(blocks.E, 2) / max(blocks.nC, 1e-300))
    if strict:
        _check_strict_kyp(t, blocks, B, split, rtol)
    else:
        _check_nonstrict_kyp(t, blocks, B, split, pr_rtol)
    if diagnostics and np.any(D != 0):
        t.margins["kyp_block_min_eig_rel"] = blocks.full_block_margin(B, C, D)
    if (strict and t.fails and len(t.fails) == len(t.floor_only) and n + m <= exact_max_size
            and k in (0, m) and np.array_equal(Pm, Pm.T)):
        ok = _exact_strict_check(A, B, C, D, Pm, full_null=(k == m))
        t.margins["exact"] = bool(ok)
        if ok:
            t.fails = []
        else:
            t.fails.append("the exact rational check failed")
    lim = RIGOROUS_CHECK_MAX_STATES if rigorous_max_states is None else int(rigorous_max_states)
    if (strict and t.fails and len(t.fails) == len(t.floor_only) and "exact" not in t.margins and n <= lim
            and k in (0, m) and np.array_equal(Pm, Pm.T)):
        proved = _rigorous_definiteness(A, B, C, D, Pm)
        if proved is not None:
            t.margins["rigorous"] = proved
            if proved:
                t.fails = []
            else:
                t.fails.append("the ball-arithmetic check did not prove it")
    return t.result()


#: :func:`check_kyp_certificate`: a strict certificate that fails only by the rounding floor is decided in
#: ball arithmetic up to this many states (python-flint). Measured: 0.4 s for a 160-state modal beam.
RIGOROUS_CHECK_MAX_STATES = 200


def _given_P_definite(P: np.ndarray) -> bool:
    """``P > 0`` beyond ``DECISION_FACTOR`` times the rounding floor after the Jacobi scaling, or proved in ball
    arithmetic (python-flint) when the floor does not decide."""
    Ps = symmetrize(P)
    lam, _, floor = _jacobi_min_eig(Ps, np.abs(Ps))
    if lam > DECISION_FACTOR * floor:
        return True
    if not np.isfinite(lam) or lam <= -DECISION_FACTOR * floor:
        return False
    from .rigorous import rigorous_positive_definite

    return rigorous_positive_definite(Ps) is True


def _rigorous_definiteness(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, P: np.ndarray
                           ) -> bool | None:
    """True when :func:`~lmispr.certify.checks.rigorous.rigorous_kyp_check` proves the strict certificate, False
    when it does not, None without python-flint (or when it raises)."""
    try:
        from .rigorous import require_flint, rigorous_kyp_check

        require_flint()
    except ImportError:
        return None
    try:
        return rigorous_kyp_check(A, B, C, D, P, strict=True).proved is True
    except (ArithmeticError, ValueError, MemoryError):
        return None


@dataclass
class _Tally:
    """The failures and margins collected by the steps of :func:`check_kyp_certificate`."""

    fails: list[str] = field(default_factory=list)
    margins: dict[str, float] = field(default_factory=dict)
    floor_only: list[str] = field(default_factory=list)    # failed only by the rounding floor

    def definite(self, lam: float, nrm: float, floor: float, rtol: float, msg: str) -> None:
        """Require ``lam > max(rtol * nrm, DECISION_FACTOR * floor)``; else record ``msg``."""
        if not lam > max(rtol * nrm, DECISION_FACTOR * floor):
            self.fails.append(msg)
            if lam > rtol * nrm:
                self.floor_only.append(msg)

    def result(self) -> KYPCheck:
        return KYPCheck(not self.fails, self.margins, tuple(self.fails))


def _check_feedthrough(t: _Tally, D: np.ndarray, split: Any, strict: bool, rtol: float, pr_rtol: float,
                       static: bool) -> None:
    """``D + D' >= 0`` on the directions treated as its null space; for a static gain, all of it."""
    m = D.shape[0]
    lamR, k = split.eigenvalues, split.null_dim
    nR = float(np.linalg.norm(D + D.T, 2)) if m else 0.0
    rnd_R = 8.0 * (m + 1) * _EPS * max(nR, 1e-300)
    if k:
        low = float(lamR[0])
        lim = rnd_R if strict else pr_rtol * max(nR, 1.0)
        if low < -lim:
            t.fails.append(f"D + D' has eigenvalue {low:.3g} < 0 on the directions treated as its null space")
    if not static:
        return
    if strict:
        if k:
            t.fails.append("a static gain needs D + D' > 0, found a null space")
        elif m and lamR[0] <= max(rtol * nR, rnd_R):
            t.fails.append(f"D + D' is not positive definite (lambda_min = {lamR[0]:.3g})")
    elif m and lamR[0] < -pr_rtol * max(nR, 1.0):
        t.fails.append(f"D + D' is not positive semidefinite (lambda_min = {lamR[0]:.3g})")
    t.margins["feedthrough_min_eig_rel"] = float(lamR[0] / max(nR, 1e-300)) if m else 0.0


def _checked_P(t: _Tally, P: Any, n: int, rtol: float, diagnostics: bool = True
               ) -> KYPCheck | tuple[np.ndarray, float, np.ndarray]:
    """``P`` finite, ``n x n`` and symmetric, then :func:`_check_P_definite`.

    Returns ``(P_sym, ||P||, P_as_given)`` (the unsymmetrised array is what the exact rational checks
    test), or a failed :class:`KYPCheck`.
    """
    Pm = np.asarray(P, dtype=float) if P is not None else None
    if Pm is None or Pm.shape != (n, n) or not np.all(np.isfinite(Pm)):
        return KYPCheck(False, t.margins, (f"P must be a finite {n} x {n} matrix",))
    if np.linalg.norm(Pm - Pm.T) > 1e-10 * max(float(np.linalg.norm(Pm)), 1e-300):
        t.fails.append("P is not symmetric")
    Ps = symmetrize(Pm)
    return Ps, _check_P_definite(t, Ps, rtol, diagnostics), Pm


def _check_P_definite(t: _Tally, Ps: np.ndarray, rtol: float, diagnostics: bool = True) -> float:
    """``P > 0`` after the Jacobi scaling, beyond the rounding floor; returns ``||P||`` (NaN without diagnostics)."""
    lamP, nPh, floorP = _jacobi_min_eig(Ps, np.abs(Ps))
    nP = float("nan")
    if diagnostics:                       # the unscaled margin is reported, never decided on
        eP = np.linalg.eigvalsh(Ps)
        nP = float(np.max(np.abs(eP)))
        t.margins["P_min_eig_rel"] = float(eP[0] / max(nP, 1e-300))
    t.margins["P_min_eig_scaled"] = float(lamP / nPh)
    t.definite(lamP, nPh, floorP, rtol, f"P is not positive definite (scaled lambda_min = {lamP:.3g})")
    return nP


@dataclass
class _KYPBlocks:
    """The blocks of the KYP matrix at ``P`` and the magnitudes of their summed terms."""

    Ps: np.ndarray
    L: np.ndarray           # PA + A'P
    magL: np.ndarray
    E: np.ndarray           # PB - C'
    sP: np.ndarray          # diag(P)^-1/2
    nC: float
    Mc: np.ndarray          # the compressed KYP matrix
    Mag: np.ndarray

    @classmethod
    def build(cls, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, Ps: np.ndarray,
              split: Any) -> "_KYPBlocks":
        n = A.shape[0]
        absP, absA = np.abs(Ps), np.abs(A)
        dP = np.diag(Ps)
        sP = 1.0 / np.sqrt(dP) if np.all(dP > 0) else np.ones(n)
        PA, aPA = _times_sparse(Ps, A), _times_sparse(absP, absA)
        L = symmetrize(PA + PA.T)             # P A + A' P (P symmetric)
        magL = aPA + aPA.T
        E = Ps @ B - C.T
        W1 = split.W1
        E1 = E @ W1
        L1 = symmetrize(W1.T @ (D + D.T) @ W1)
        Mc = np.block([[L, E1], [E1.T, -L1]])
        magE1 = absP @ np.abs(B @ W1) + np.abs(C.T @ W1)
        Mag = np.block([[magL, magE1], [magE1.T, np.abs(L1)]])
        return cls(Ps, L, magL, E, sP, float(np.linalg.norm(C, 2)), Mc, Mag)

    def lyapunov_margin(self, A: np.ndarray, nP: float) -> float:
        """``lambda_min(-(PA + A'P)) / (||P|| ||A||)``."""
        return float(np.linalg.eigvalsh(-self.L)[0]) / max(nP * _norm_bound(A), 1e-300)

    def full_block_margin(self, B: np.ndarray, C: np.ndarray, D: np.ndarray) -> float:
        """``lambda_min(-M(P))`` of the full KYP matrix, relative to its magnitude bound."""
        R = D + D.T
        Mfull = np.block([[self.L, self.E], [self.E.T, -R]])
        magE = np.abs(self.Ps) @ np.abs(B) + np.abs(C.T)
        magF = np.block([[self.magL, magE], [magE.T, np.abs(R)]])
        return float(np.linalg.eigvalsh(-Mfull)[0] / max(_norm_bound(magF), 1e-300))


def _times_sparse(M: np.ndarray, A: np.ndarray) -> np.ndarray:
    """``M @ A``; by a sparse product when ``A`` is mostly zeros (a block-diagonal modal ``A``: ``O(n^2)``).

    The zero entries of ``A`` add exact zeros to each sum, so both ways form
    the same products and differ only in the order of the nonzero terms.
    """
    n = A.shape[0]
    if n >= 200 and np.count_nonzero(A) <= 0.02 * n * n:
        return np.asarray((sp.csr_matrix(A).T @ M.T).T)
    return M @ A


def _check_equality(t: _Tally, b: _KYPBlocks, B: np.ndarray, C: np.ndarray, W2: np.ndarray, eq_rtol: float) -> None:
    """``(P B - C') W2 = 0``, measured after the Jacobi scaling of ``P``, channel by channel.

    The scaled relative residual of every column (channel) must be at most ``eq_rtol`` plus
    :data:`~lmispr.certify.numerics.decisions.DECISION_FACTOR` times the relative
    rounding bound ``gamma_(n+1) (|P| |B W2| + |C' W2|)`` of forming it.
    """
    E2 = b.E @ W2
    C2t = C.T @ W2
    t.margins["PB_residual_rel"] = float(np.linalg.norm(E2, 2) / max(b.nC, 1e-300))
    # per channel: column j of the residual against column j of C' W2 (and its own rounding bound)
    den = np.maximum(np.linalg.norm(b.sP[:, None] * C2t, axis=0), 1e-300)
    res = np.linalg.norm(b.sP[:, None] * E2, axis=0) / den
    n = b.Ps.shape[0]
    rnd = gamma(n + 1) * (np.abs(b.Ps) @ np.abs(B @ W2) + np.abs(C2t))
    rnd_rel = np.linalg.norm(b.sP[:, None] * rnd, axis=0) / den
    j = int(np.argmax(res - DECISION_FACTOR * rnd_rel))
    res, rnd_rel = float(res[j]), float(rnd_rel[j])
    t.margins["PB_residual_scaled"] = res
    t.margins["PB_residual_rounding"] = rnd_rel
    lim = eq_rtol + DECISION_FACTOR * rnd_rel
    if not res <= lim:
        t.fails.append(f"(PB - C') W2 = 0 fails: scaled relative residual {res:.3g} > {lim:.3g} "
                       f"(eq_rtol {eq_rtol:g} plus {DECISION_FACTOR:g} x the rounding bound {rnd_rel:.3g})")


def _check_strict_kyp(t: _Tally, b: _KYPBlocks, B: np.ndarray, split: Any, rtol: float) -> None:
    """The compressed KYP matrix negative definite, and ``B W2`` of full column rank."""
    lamM, nMh, floorM = _jacobi_min_eig(-b.Mc, b.Mag)
    t.margins["kyp_min_eig_scaled"] = float(lamM / nMh)
    t.definite(lamM, nMh, floorM, rtol, f"the compressed KYP matrix is not negative definite (scaled lambda_min "
                                        f"of its negative = {lamM:.3g}, floor {max(rtol * nMh, floorM):.3g})")
    if split.null_dim:
        B2 = B @ split.W2
        S2 = symmetrize(B2.T @ b.Ps @ B2)
        lamB, nBh, floorB = _jacobi_min_eig(S2, np.abs(B2).T @ np.abs(b.Ps) @ np.abs(B2))
        t.margins["null_input_rank_margin"] = float(lamB / nBh)
        t.definite(lamB, nBh, floorB, rtol, "B W2 does not have full column rank (B2' P B2 is singular)")


def _check_nonstrict_kyp(t: _Tally, b: _KYPBlocks, B: np.ndarray, split: Any, pr_rtol: float) -> None:
    """The compressed KYP matrix negative semidefinite up to ``pr_rtol``.

    The states are scaled by ``diag(P)^-1/2`` (``P > 0`` was checked) and the
    inputs by their own magnitude; a positive slack is measured relative to
    the scaled magnitudes.
    """
    n, W1 = b.Ps.shape[0], split.W1
    du = np.diag(b.Mag)[n:] + np.diag(np.abs(W1.T @ B.T @ b.Ps @ B @ W1)) if W1.shape[1] else np.zeros(0)
    du = np.where(du > 0, du, 1.0)
    s = np.concatenate([b.sP, 1.0 / np.sqrt(du)])
    Ms = s[:, None] * b.Mc * s[None, :]
    nMs = max(_norm_bound(s[:, None] * b.Mag * s[None, :]), 1e-300)
    lmax = float(np.linalg.eigvalsh(symmetrize(Ms))[-1])
    t.margins["kyp_max_eig_scaled"] = lmax / nMs
    if not lmax <= pr_rtol * nMs:
        t.fails.append(f"the compressed KYP matrix is not negative semidefinite (scaled lambda_max "
                       f"{lmax / nMs:.3g} > {pr_rtol:g})")


def _eigen_refutation(s: StateSpaceData, ev: Mapping[str, Any], reason: str, htol: float,
                      work: Any = None) -> bool:
    """Re-decide an eigenvalue witness from a fresh working realization of ``s`` (or ``work``).

    The eigenvalue and its bound come from the working realization; the
    hidden-mode (PBH) rank decision of ``hidden_marginal_mode`` is made on the
    given ``(A, B, C)``, where the data decide it: a modal basis of condition
    ``1e8`` (a rigid mode next to a resonance) can make a controllable mode
    look uncontrollable.
    """
    work = working_realization(s) if work is None else work
    lam = complex(float(ev["eigenvalue_real"]), float(ev["eigenvalue_imag"]))
    eig, bnd = work.eigenvalues, work.eigenvalue_bounds
    if eig.size == 0:
        return False
    i = int(np.argmin(np.abs(eig - lam)))
    if not abs(eig[i] - lam) <= max(1e-6 * max(abs(lam), 1e-300), 10.0 * bnd[i]):
        return False
    l, b = eig[i], bnd[i]
    thr = htol * float(np.max(np.abs(eig)))
    stable = decide(-l.real, thr, b).holds
    unstable = decide(l.real, thr, b).holds is True
    if reason == "not_hurwitz":
        return stable is False
    if reason == "unstable":
        return unstable
    h = hidden_mode_test(s.A, s.B, s.C, l)
    return bool(stable is False and not unstable and h["controllable"] != h["observable"])


def _frequency_refutation(s: StateSpaceData, ev: Mapping[str, Any], strict: bool,
                          tolerances: Mapping[str, float], work: Any = None) -> bool:
    """Re-decide a frequency witness: dense solves with error bounds (see :func:`frequency_decision`)."""
    tol = float(tolerances["tol"])
    w = float(ev["omega"])
    if not math.isfinite(w):
        R = s.D + s.D.T
        lam = float(np.linalg.eigvalsh(R)[0])
        nR = float(np.linalg.norm(R, 2))
        return bool(lam <= tol * nR if strict else lam < -tol * max(nR, 1.0))
    an = _setup(s, strict, tolerances, work)
    src = "zero_of_G"
    if ev.get("metric") == "reduced":
        if not _spr_necessary(an) or an.ev_r is None:
            return False
        src = ""
    _, d = frequency_verdict(an, float(an.scaling.omega_to_scaled(w)), src, strict)
    return d.holds is False


def check_refutation(system: StateSpaceData, evidence: Mapping[str, Any], strict: bool,
                     tolerances: Mapping[str, float], work: Any = None) -> bool:
    """Recompute the witness of a refutation (``evidence`` as stored by the certifier) from ``system``.

    ``tolerances`` holds the tolerances of the exact test (``tol``,
    ``hurwitz_tol``, ``axis_tol``, ``feedthrough_tol``). True when the witness
    still shows the violation, decided against its rounding-error bound
    (``work``: a working realization of ``system`` already computed, to
    save its cost; by default a fresh one)
    (:mod:`lmispr.certify.numerics.decisions`): an eigenvalue from a fresh working
    realization with its bound, the Hermitian part at ``omega`` by dense
    solves with the bound of
    :func:`~lmispr.certify.numerics.frequency.bounded_response`, ``D + D'`` under the
    stored congruence, or the Markov-parameter conditions.

    Examples
    --------
    >>> from lmispr.systems import as_statespace_data
    >>> s = as_statespace_data(([[-1.0]], [[1.0]], [[-1.0]]))
    >>> ev = {"reason": "cb_not_positive_definite"}
    >>> check_refutation(s, ev, True, {"tol": 1e-9, "hurwitz_tol": 1e-9, "axis_tol": 1e-5, "feedthrough_tol": 1e-12})
    True
    """
    ev, s = evidence, system
    reason = ev.get("reason")
    try:
        if reason in ("not_hurwitz", "unstable", "hidden_marginal_mode"):
            return _eigen_refutation(s, ev, str(reason), float(tolerances["hurwitz_tol"]), work)
        if reason == "feedthrough_not_psd":
            if "channel_scaling" in ev:
                # the witness is a congruence S (D + D') S with a negative eigenvalue (same inertia)
                sv = np.asarray(ev["channel_scaling"], dtype=float)
                Rs = sv[:, None] * (s.D + s.D.T) * sv[None, :]
                return bool(np.linalg.eigvalsh(0.5 * (Rs + Rs.T))[0] < float(ev["threshold"]))
            return bool(np.linalg.eigvalsh(s.D + s.D.T)[0] < float(ev["threshold"]))
        if reason in ("hermitian_part_not_positive_definite", "hermitian_part_negative"):
            return _frequency_refutation(s, ev, strict, tolerances, work)
        if reason in ("cb_not_symmetric", "cb_not_positive_definite", "high_frequency_condition",
                      "zero_not_in_open_lhp"):
            r = necessary_conditions(s, strict=strict, work=work, **dict(tolerances))
            return bool(r.holds is False and r.reason == reason)
    except (KeyError, ValueError, TypeError, np.linalg.LinAlgError):
        return False
    return False


def _kyp_kwargs(strict: bool, null_dim: int, tolerances: Mapping[str, float]) -> dict[str, Any]:
    return {"strict": strict, "null_dim": null_dim, "rtol": float(tolerances["rtol"]),
            "eq_rtol": float(tolerances["eq_rtol"]), "pr_rtol": float(tolerances["pr_rtol"]),
            "feedthrough_tol": float(tolerances["feedthrough_tol"]),
            "rigorous_max_states": int(tolerances.get("rigorous_check_max_states", RIGOROUS_CHECK_MAX_STATES))}


def _transfer(working: StateSpaceData, T: np.ndarray, P_w: np.ndarray, res: Mapping[str, float],
              system: StateSpaceData, null_dim: int, Ti: np.ndarray | None = None) -> dict[str, Any]:
    """Does the certificate survive the perturbation that makes the working realization exactly similar?

    The given system is exactly similar to ``(A_w + F_A, B_w + F_B, C_w + F_C, D)``
    with ``F_A = T^-1 R_A``, ``R_A = A T - T A_w`` (``F_B = -T^-1 R_B``,
    ``F_C = R_C`` likewise; the residuals of :func:`similarity_residuals`);
    the compressed KYP matrix at ``P_w`` moves by at most
    ``2 ||P_w F_A|| + 2 (||P_w F_B|| + ||F_C||)``, bounded first by
    ``2 ||P_w|| ||T^-1|| ||R_A|| + ...`` and, when that does not decide, by
    ``2 ||(P_w T^-1) R_A||_F + ...`` with the products' rounding and one
    unit of the residuals' own rounding added (often orders of magnitude smaller: the product of the norms ignores
    that ``P_w`` and ``T^-1`` are large in different directions). The
    certificate transfers (to first order, with the computed residuals) when
    that is below ``lambda_min`` of its negative.
    """
    aT = np.abs(T)
    A, B, C = system.A, system.B, system.C
    fA = res["A"] * float(np.linalg.norm(np.abs(A) @ aT + _times_sparse(aT, np.abs(working.A))))
    fB = res["B"] * float(np.linalg.norm(aT @ np.abs(working.B) + np.abs(B)))
    fC = res["C"] * float(np.linalg.norm(np.abs(C) @ aT + np.abs(working.C)))
    try:
        nTi = norm_bound(np.linalg.inv(T) if Ti is None else Ti)
    except np.linalg.LinAlgError:
        return {"certificate_transfers": False}
    nP = norm_bound(P_w)
    move = 2.0 * nP * nTi * fA + 2.0 * (nP * nTi * fB + fC)
    split = feedthrough_split(working.D, null_dim)
    E1 = (P_w @ working.B - working.C.T) @ split.W1
    L = symmetrize(_times_sparse(P_w, working.A) + _times_sparse(P_w.T, working.A).T)
    R1 = symmetrize(split.W1.T @ (working.D + working.D.T) @ split.W1)
    margin = float(np.linalg.eigvalsh(-np.block([[L, E1], [E1.T, -R1]]))[0])
    if not margin > move and np.isfinite(margin) and margin > 0:
        # the same first-order bound with the norm of the product for the product of the norms:
        # ||P_w F_A|| = ||(P_w T^-1) R_A|| <= ||P_w|| ||T^-1|| ||R_A|| (likewise for B); three n^3 products, only
        # when the cheap bound does not decide. The products' own rounding is added.
        Ti_ = np.linalg.inv(T) if Ti is None else Ti
        G = P_w @ Ti_
        RA = A @ T - _times_sparse(T, working.A)
        RB = T @ working.B - B
        RC = C @ T - working.C
        g, u = gamma(T.shape[0] + 2), 0.5 * EPS
        aG = np.abs(G)
        # the computed residuals are themselves rounded: one unit of the rounding of their terms is added (with
        # it the bound covered the perturbation of the exactly computed residuals on every case and OpenBLAS
        # kernel tried; without it, one case on one kernel fell 8 % short)
        mA = np.abs(A) @ aT + _times_sparse(aT, np.abs(working.A))
        mB = aT @ np.abs(working.B) + np.abs(B)
        dA = float(np.linalg.norm(G @ RA)) + float(np.linalg.norm(aG @ (g * np.abs(RA) + u * mA)))
        dB = float(np.linalg.norm(G @ RB)) + float(np.linalg.norm(aG @ (g * np.abs(RB) + u * mB)))
        dC = float(np.linalg.norm(RC)) + u * float(np.linalg.norm(np.abs(C) @ aT + np.abs(working.C)))
        tight = 2.0 * dA + 2.0 * (dB + dC)
        if np.isfinite(tight):
            move = min(move, tight)
    return {"certificate_transfers": bool(margin > move), "transfer_margin": margin, "transfer_perturbation": move}


def _consistency(P: np.ndarray, Pw: np.ndarray, T: np.ndarray, Ti: np.ndarray | None = None) -> tuple[float, float]:
    """``||S (P - T^-T P_w T^-1) S||`` with ``S = diag(P)^-1/2``, and the limit ``1e-8 + 100 eps cond(T)``.

    The Jacobi scaling makes the comparison relative entry by entry (``P`` is
    positive definite, so its diagonal carries its size), which a 1 % change
    of ``P`` cannot pass however ill-conditioned ``T`` is.
    """
    d = np.diag(P)
    if P.shape != Pw.shape or np.any(d <= 0) or not np.all(np.isfinite(P)):
        return np.inf, 0.0
    try:
        lu = sla.lu_factor(T)
        X = sla.lu_solve(lu, Pw, trans=1)                       # T^-T P_w
        Pm = sla.lu_solve(lu, X.T, trans=1).T                   # T^-T P_w T^-1
    except (np.linalg.LinAlgError, ValueError):
        return np.inf, 0.0
    s = 1.0 / np.sqrt(d)
    res = norm_bound(s[:, None] * (P - Pm) * s[None, :])
    cond = float(np.linalg.norm(T) * np.linalg.norm(sla.lu_solve(lu, np.eye(T.shape[0])) if Ti is None else Ti))
    return res, 1e-8 + 100.0 * EPS * cond


def cb_uncertainty(system: StateSpaceData, working: StateSpaceData | None, T: Any, null_dim: int,
                   residuals: Mapping[str, float] | None = None, Ti: Any = None) -> float:
    """The asymmetry of ``C2 B2`` (null space of ``D + D'``) that the data cannot resolve, absolute.

    The rounding bound of ``C2 B2`` in the given coordinates
    (:func:`~lmispr.certify.numerics.markov.cb_symmetry`; zero when the asymmetry is
    decided) plus, for a working realization, the change of ``C_w B_w``
    under the perturbation that makes its similarity exact:
    ``||T^-1|| e_B ||C2_w|| + e_C ||B2_w||`` with ``e_B`` the residual of
    ``T B_w = B`` (its recorded relative level times its magnitude) and
    ``e_C`` the rounding ``gamma_n |C| |T|`` of ``C_w = C T``. A collocated
    mode of a structure given in physical coordinates has ``C_k' = p B_k``
    in the working coordinates only to that level, and no ``P`` satisfies
    ``P B2 = C2'`` better than this asymmetry over ``||B2|| ||C2||``.
    ``residuals``: :func:`similarity_residuals` of ``(system, working, T)``
    when already computed; ``Ti``: ``T^-1`` when already computed.

    Examples
    --------
    >>> from lmispr.systems import as_statespace_data
    >>> bool(cb_uncertainty(as_statespace_data(([[-1.0]], [[1.0]], [[1.0]])), None, None, 1) < 1e-14)
    True
    """
    if not null_dim:
        return 0.0
    split = feedthrough_split(system.D, null_dim)
    sym = cb_symmetry(system, split)
    out = float(sym.bound) if sym.holds is not False else 0.0
    if working is None or T is None or np.size(T) == 0:
        return out
    T = np.asarray(T, dtype=float)
    W2 = split.W2
    res = similarity_residuals(system, working, T) if residuals is None else residuals
    try:
        nTi = float(np.linalg.norm(np.linalg.inv(T) if Ti is None else np.asarray(Ti, dtype=float)))
    except np.linalg.LinAlgError:
        return np.inf
    aT = np.abs(T)
    eB = res["B"] * float(np.linalg.norm(aT @ np.abs(working.B @ W2) + np.abs(system.B @ W2)))
    eC = gamma(T.shape[0]) * float(np.linalg.norm(np.abs(W2.T @ system.C) @ aT))
    return out + nTi * eB * float(np.linalg.norm(W2.T @ working.C)) + eC * float(np.linalg.norm(working.B @ W2))


def _equality_rtol(system: StateSpaceData, working: StateSpaceData | None, T: Any, null_dim: int,
                   residuals: Mapping[str, float] | None = None, Ti: Any = None) -> float:
    """:data:`~lmispr.certify.numerics.decisions.DECISION_FACTOR` times :func:`cb_uncertainty` over ``||B2|| ||C2||``."""
    if not null_dim:
        return 0.0
    W = working if working is not None else system
    W2 = feedthrough_split(system.D, null_dim).W2
    nb = float(np.linalg.norm(W.B @ W2, 2))
    nc = float(np.linalg.norm(W2.T @ W.C, 2))
    return DECISION_FACTOR * cb_uncertainty(system, working, T, null_dim, residuals, Ti) / max(nb * nc, 1e-300)


def check_certificate(system: StateSpaceData, P: Any, strict: bool, null_dim: int, tolerances: Mapping[str, float],
                      *, working: StateSpaceData | None = None, T: Any = None, P_working: Any = None
                      ) -> tuple[bool, dict[str, float], dict[str, Any]]:
    """The independent check of a certificate, in the given and, if any, in the working coordinates.

    Without ``working``: :func:`check_kyp_certificate` of ``P`` on
    ``system``. With it: the similarity residuals of
    :func:`~lmispr.certify.numerics.working.similarity_residuals` must be at rounding
    level (:func:`~lmispr.certify.numerics.working.similarity_tolerance`), and
    ``P_working`` must pass :func:`check_kyp_certificate` on ``working``.
    ``P`` is then checked on ``system`` as well: when that passes,
    ``info["P_checked_in_given"]`` is True; when the given coordinates are
    too ill-conditioned for it, ``P`` must instead equal
    ``T^-T P_working T^-1`` (Jacobi-scaled, see :func:`_consistency`). Returns ``(ok, margins, info)``: the margins of the check
    that decided (the working realization's when there is one) and the
    diagnostics (``failures``, ``similarity_residuals``, the transfer test
    of :func:`_transfer` for strict certificates).

    Examples
    --------
    >>> from lmispr.systems import as_statespace_data
    >>> s = as_statespace_data(([[-1.0]], [[1.0]], [[2.0]]))
    >>> tols = {"rtol": 0.0, "eq_rtol": 1e-9, "pr_rtol": 1e-7, "feedthrough_tol": 1e-12}
    >>> check_certificate(s, [[2.0]], True, 1, tols)[0]
    True
    """
    kw = _kyp_kwargs(strict, null_dim, tolerances)
    if working is None:
        kw["eq_rtol"] += _equality_rtol(system, working, T, null_dim)
        chk = check_kyp_certificate(system.A, system.B, system.C, system.D, P, **kw)
        return chk.ok, dict(chk.margins), {"failures": list(chk.failures), "P_checked_in_given": bool(chk.ok),
                                           "decided_in": "given"}
    T = np.asarray(T, dtype=float)
    fails: list[str] = []
    res = similarity_residuals(system, working, T)
    try:
        Ti = np.linalg.inv(T)                  # once, for the norm bounds of the three steps below
    except np.linalg.LinAlgError:
        Ti = None
    data_rtol = _equality_rtol(system, working, T, null_dim, res, Ti)
    kw["eq_rtol"] += data_rtol
    lim = similarity_tolerance(system.nstates)
    info: dict[str, Any] = {"similarity_residuals": res, "similarity_tolerance": lim, "eq_rtol_data": data_rtol}
    if not max(res.values()) <= lim:
        fails.append(f"the working realization is not similar to the system: residuals {res} > {lim:.3g}")
    if P_working is None:
        return False, {}, {"failures": fails + ["no working-realization certificate"]}
    Pw = np.asarray(P_working, dtype=float)
    chk_w = check_kyp_certificate(working.A, working.B, working.C, working.D, Pw, **kw)
    fails += [f"working realization: {f}" for f in chk_w.failures]
    # in the given coordinates only the decision is used (the margins reported are the working realization's)
    chk_g = (check_kyp_certificate(system.A, system.B, system.C, system.D, P, diagnostics=False, **kw)
             if P is not None else None)
    info["P_checked_in_given"] = bool(chk_g is not None and chk_g.ok)
    if chk_g is not None and not chk_g.ok:
        info["given_check_failures"] = list(chk_g.failures)
        cons, lim_c = _consistency(np.asarray(P, dtype=float), Pw, T, Ti)
        info["P_consistency"] = cons
        if not cons <= lim_c:
            fails.append(f"P is not T^-T P_working T^-1 (Jacobi-scaled residual {cons:.3g} > {lim_c:.3g})")
        elif not strict and not _given_P_definite(np.asarray(P, dtype=float)):
            # a PR certificate has no margin that could carry it across the similarity (no transfer test): its
            # P must at least be positive definite for the given data. A rigid-body mode whose position is
            # unobservable (a Jordan block at 0) has a modal working realization with two simple eigenvalues
            # near 0 and a P_w > 0 there, but T^-T P_w T^-1 is singular: the realization is not PR
            fails.append("P is not decidedly positive definite in the given coordinates")
    elif chk_g is None:
        fails.append("no certificate P for the given coordinates")
    if strict and not fails:
        info.update(_transfer(working, T, Pw, res, system, null_dim, Ti))
    if fails and P is not None and strict and chk_g is not None and chk_g.ok:
        # the working realization does not carry the certificate (not similar to rounding level, or P_working
        # fails there), and the given coordinates are the ill-conditioned ones, where the floating-point check
        # is loosest (its equality tolerance grows with |P| |B|): P is accepted on the given data only with a
        # proof, in ball arithmetic (a rounded P of a system that is not SPR passed the plain check there)
        k = int(null_dim)
        m = system.ninputs
        lim = int(tolerances.get("rigorous_check_max_states", RIGOROUS_CHECK_MAX_STATES))
        Ps = symmetrize(np.asarray(P, dtype=float))      # the ball check proves its symmetric part
        if system.nstates <= lim and k in (0, m) \
                and _rigorous_definiteness(system.A, system.B, system.C, system.D, Ps):
            chk_o = check_kyp_certificate(system.A, system.B, system.C, system.D, P, **kw)
            info.update({"decided_in": "given", "working_check_failures": fails, "failures": [],
                         "P_checked_in_given": True, "given_proof": "rigorous"})
            return True, dict(chk_o.margins), info
    info["decided_in"] = "working"
    info["failures"] = fails
    return not fails, dict(chk_w.margins), info
