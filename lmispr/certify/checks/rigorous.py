"""A proof for the given floating-point data: the KYP certificate checked in ball arithmetic.

:func:`rigorous_kyp_check` (behind ``Certificate.verify(rigorous=True)``)
decides, with python-flint's ``arb`` balls (the optional extra
``lmispr[rigorous]``), whether a KYP matrix ``P`` proves positive realness of
the realization ``(A, B, C, D)`` *as stored*: every float is an exact
rational number, and every operation below encloses the exact result in a
ball, so a True answer is a theorem about those rational data. Nothing is
inferred from floating-point eigenvalues except the choice of the test
vectors and congruences, which are then used exactly.

**What True proves.** For continuous time, with ``M(X)`` the KYP matrix
``[[X A + A' X, X B - C'], [B' X - C, -(D + D')]]``:

* ``D + D'`` positive definite: the symmetric part ``P_s = (P + P')/2`` of
  the given ``P`` has ``P_s > 0`` and ``M(P_s) < 0`` (negative definite).
* ``D = 0``: no float ``P`` satisfies ``P B = C'`` exactly in general, so an
  exact certificate near ``P`` is enclosed. With ``R = C' - P_s B`` and
  ``G = (B'B)^-1`` (its existence is proved: ``B`` has full column rank),
  ``E = R G B' + B G R' - B G (B'R) G B'`` is symmetric when ``CB`` is
  exactly symmetric (checked in rational arithmetic) and satisfies ``E B = R``,
  so ``P~ = P_s + E`` satisfies ``P~ B = C'`` *exactly*. True means: ``CB``
  is exactly symmetric, and ``P~ > 0`` and ``P~ A + A' P~ < 0`` hold for every
  matrix in the ball that encloses ``P~``. With ``P~ B = C'`` this is the
  strict KYP certificate of ``D = 0`` (so ``A`` is Hurwitz, ``CB = B' P~ B > 0``
  and ``G`` is SPR).
* discrete time (``dt`` set): ``P_s > 0`` and
  ``[[A'P_s A - P_s, A'P_s B - C'], [B'P_s A - C, B'P_s B - (D + D')]] < 0``.

Each of these implies that the exact rational realization is SPR (hence PR);
for a PR certificate (``strict=False``) the same strict conditions are tested,
since a non-strict inequality with exact zeros (a lossless mode) cannot be
proved by enclosures: such certificates give None.

**Definiteness** of an enclosed symmetric matrix ``M`` is proved by
congruence: ``M`` is scaled by a float diagonal ``S`` (its Jacobi scaling),
``V`` is the float eigenvector matrix of the midpoint of ``S M S``, and
``K = V' S M S V`` is enclosed. The Gershgorin discs of ``K`` must lie in
the open right half-plane, and those of ``V'V`` must exclude 0 (so ``V`` is
nonsingular); by Sylvester's law of inertia ``M`` is then positive definite.

When that test is undecided (a matrix whose scaled condition is beyond about ``1/(n eps)``) and
``n + m <= 120``, the whole check is repeated at 212 bits, where the products of the doubles are formed
almost exactly. The scaled matrices then also get a ball Cholesky factorization: every pivot
provably positive proves definiteness, since the exact matrix's lower triangle lies in the balls.

**What False proves** (a rigorous counterexample): a float vector ``x`` with
the exact quadratic form on the wrong side of zero (``x'P_s x <= 0``, or
``x'M x >= 0`` for the matrix that must be negative definite; for ``D = 0``
these refer to the corrected ``P~``), or, for ``D = 0``, that ``CB`` is not
exactly symmetric (then no symmetric ``P`` satisfies ``P B = C'``).

**None**: undecided (the enclosures are too wide, ``D + D'`` singular but
not zero, a non-strict certificate that is not strict, or ``B`` without
full column rank).

The cost is a few products of ``(n + m)``-square ball matrices and one
symmetric eigendecomposition per definiteness test: well under a second at
``n = 200``.

Examples
--------
>>> from lmispr.certify.checks.rigorous import rigorous_kyp_check
>>> rigorous_kyp_check([[-1.0]], [[1.0]], [[2.0]], [[0.0]], [[2.0]]).proved
True
>>> r = rigorous_kyp_check([[-1.0]], [[1.0]], [[2.0]], [[0.0]], [[-2.0]])    # a tampered P
>>> r.proved, r.reason
(False, 'equality_residual_too_large')
>>> rigorous_kyp_check([[-1.0]], [[1.0]], [[2.0]], [[1.0]], [[-2.0]]).reason  # D + D' > 0
'P_not_positive_definite'
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Mapping

import numpy as np

__all__ = ["RigorousCheck", "rigorous_kyp_check", "rigorous_positive_definite", "rigorous_verify", "require_flint",
           "CHOLESKY_MAX_SIZE", "RETRY_PREC", "RIGOROUS_TRANSFER_MAX_STATES"]

#: When the Gershgorin test is undecided, the whole check is repeated at :data:`RETRY_PREC` bits with
#: a ball Cholesky factorization of the scaled matrices up to this size (a Python loop, ``O(N^3)`` balls).
CHOLESKY_MAX_SIZE = 120
#: The precision of that retry (the products of doubles are then formed almost exactly).
RETRY_PREC = 212
#: ``certify_spr`` / ``certify_pr``: when the first-order bound does not show that a certificate built in a
#: working realization transfers to the given data (``evidence["certificate_transfers"]``), the reported ``P``
#: is checked by :func:`rigorous_kyp_check` on the given floats up to this many states (if python-flint is
#: installed; tolerance ``rigorous_transfer_max_states``, 0 switches it off). Measured: 0.01 s at 16 states,
#: 0.1 to 0.4 s at 100 (one BLAS thread).
RIGOROUS_TRANSFER_MAX_STATES = 150


def require_flint() -> Any:
    """Import python-flint, or raise an ImportError that names the extra to install."""
    try:
        import flint
    except ImportError as exc:  # pragma: no cover - exercised by the test with a blocked import
        raise ImportError("verify(rigorous=True) needs python-flint (ball arithmetic): "
                          "pip install 'lmispr[rigorous]' (or pip install python-flint)") from exc
    return flint


@dataclass(frozen=True)
class RigorousCheck:
    """The outcome of :func:`rigorous_kyp_check`.

    Attributes
    ----------
    proved : bool or None
        True: proved (see the module docstring for the statement); False:
        disproved by a rigorous counterexample; None: undecided.
    reason : str
        ``"proved"`` or what failed or could not be decided.
    details : dict
        Per test, the smallest lower bound of the Gershgorin discs (relative
        to the scaled matrix), the form, and the radius of the enclosure of
        the correction (``D = 0``).
    """

    proved: bool | None
    reason: str
    details: Mapping[str, Any] = field(default_factory=dict)


def _arb_mat(flint: Any, X: np.ndarray) -> Any:
    X = np.asarray(X, dtype=float)
    if X.size == 0:
        return flint.arb_mat(X.shape[0], X.shape[1])
    return flint.arb_mat(X.tolist())


def _mid(M: Any) -> np.ndarray:
    r, c = M.nrows(), M.ncols()
    return np.array([float(x.mid()) for x in M.entries()], dtype=float).reshape(r, c)


def _diag_scale(flint: Any, M: Any, s: np.ndarray) -> Any:
    """``S M S`` for the float diagonal ``S = diag(s)``, entry by entry (exact enclosure)."""
    n = M.nrows()
    sa = [flint.arb(float(v)) for v in s]
    e = M.entries()
    return flint.arb_mat(n, n, [e[i * n + j] * sa[i] * sa[j] for i in range(n) for j in range(n)])


def _gershgorin_lower(K: Any) -> tuple[Any, int]:
    """The smallest ``K_ii - sum_{j != i} |K_ij|`` as a ball, and its row."""
    n = K.nrows()
    e = K.entries()
    worst, arg = None, -1
    for i in range(n):
        row = e[i * n:(i + 1) * n]
        off = sum((abs(row[j]) for j in range(n) if j != i), row[i] * 0)
        g = row[i] - off
        if worst is None or g.mid() < worst.mid():
            worst, arg = g, i
    return worst, arg


def _quadratic_form(flint: Any, M: Any, x: np.ndarray) -> Any:
    xa = _arb_mat(flint, x.reshape(-1, 1))
    return (xa.transpose() * M * xa)[0, 0]


def _positive_definite(flint: Any, M: Any, name: str, details: dict, semi: bool = False
                       ) -> tuple[bool | None, str]:
    """Prove ``M > 0`` (True), refute it by a vector (False), or neither (None); see the module docstring.

    ``semi``: only ``M >= 0`` is claimed, so a counterexample must have ``x' M x < 0``.
    """
    n = M.nrows()
    if n == 0:
        return True, ""
    Mm = _mid(M)
    Mm = 0.5 * (Mm + Mm.T)
    d = np.diag(Mm).copy()
    for i in range(n):
        if d[i] <= 0:
            if (M[i, i] < 0) if semi else (M[i, i] <= 0):
                details[name] = {"counterexample": f"e_{i}"}
                return False, f"{name}_not_positive_definite"
            return None, f"{name}_undecided"
    s = 1.0 / np.sqrt(d)
    Ms = _diag_scale(flint, M, s)
    Msm = _mid(Ms)
    w, V = np.linalg.eigh(0.5 * (Msm + Msm.T))
    if not w[0] > 0:
        x = s * V[:, 0]
        q = _quadratic_form(flint, M, x)
        details[name] = {"scaled_min_eig": float(w[0]), "form_upper": float(q.upper())}
        if (q < 0) if semi else (q <= 0):
            return False, f"{name}_not_positive_definite"
        return None, f"{name}_undecided"
    Va = _arb_mat(flint, V)
    Vt = Va.transpose()
    K = Vt * Ms * Va
    low, row = _gershgorin_lower(K)
    G = Vt * Va
    lowV, _ = _gershgorin_lower(G)
    details[name] = {"scaled_min_eig": float(w[0]), "gershgorin_lower": float(low.lower()),
                     "gershgorin_row": row, "eigenvector_gershgorin_lower": float(lowV.lower())}
    if low > 0 and lowV > 0:
        return True, ""
    if details.get("_cholesky") and n <= CHOLESKY_MAX_SIZE and _ball_cholesky(flint, Ms):
        details[name]["ball_cholesky"] = True
        return True, ""
    return None, f"{name}_undecided"


def rigorous_positive_definite(P: Any) -> bool | None:
    """``P > 0`` for the stored floats of ``P`` (its symmetric part), in ball arithmetic.

    True: proved; False: disproved by a vector; None: undecided (or python-flint missing). One ``n x n``
    eigendecomposition in double precision and a few ball products.

    Examples
    --------
    >>> rigorous_positive_definite([[2.0, 1.0], [1.0, 2.0]]), rigorous_positive_definite([[1.0, 1.0], [1.0, 1.0]])
    (True, False)
    """
    try:
        flint = require_flint()
    except ImportError:
        return None
    P = np.atleast_2d(np.asarray(P, dtype=float))
    if P.shape[0] != P.shape[1] or not np.all(np.isfinite(P)):
        return None
    Pa = _arb_mat(flint, P)
    Ps = (Pa + Pa.transpose()) * flint.arb(0.5)
    return _positive_definite(flint, Ps, "P", {})[0]


def _ball_cholesky(flint: Any, M: Any) -> bool:
    """True when the ball Cholesky factorization of the lower triangle of ``M`` has every pivot provably > 0.

    The exact symmetric matrix's lower triangle lies in the balls used, so its Cholesky pivots lie in
    the computed pivot balls: all of them positive proves it positive definite.
    """
    n = M.nrows()
    e = M.entries()
    L = [[None] * n for _ in range(n)]
    for k in range(n):
        d = e[k * n + k]
        row_k = L[k]
        for j in range(k):
            d -= row_k[j] * row_k[j]
        if not d > 0:
            return False
        r = d.sqrt()
        row_k[k] = r
        for i in range(k + 1, n):
            x = e[i * n + k]
            row_i = L[i]
            for j in range(k):
                x -= row_i[j] * row_k[j]
            row_i[k] = x / r
    return True


def _definite(flint: Any, M: Any, name: str, details: dict, negative: bool, semi: bool = False
              ) -> tuple[bool | None, str]:
    out, why = _positive_definite(flint, -M if negative else M, name, details, semi)
    if out is False and negative:
        why = f"{name}_not_negative_definite"
    return out, why


def _exact_cb_symmetric(B: np.ndarray, C: np.ndarray) -> bool:
    """Whether ``C B`` is exactly symmetric for the rational values of the floats."""
    m = B.shape[1]
    if m <= 1:
        return True
    Bf = [[Fraction(float(v)) for v in row] for row in B]
    Cf = [[Fraction(float(v)) for v in row] for row in C]
    n = B.shape[0]
    for i in range(m):
        for j in range(i + 1, m):
            a = sum((Cf[i][k] * Bf[k][j] for k in range(n)), Fraction(0))
            b = sum((Cf[j][k] * Bf[k][i] for k in range(n)), Fraction(0))
            if a != b:
                return False
    return True


def _block(flint: Any, X11: Any, X12: Any, X22: Any) -> Any:
    """The symmetric block matrix ``[[X11, X12], [X12', X22]]`` of balls."""
    n, m = X11.nrows(), X22.nrows()
    e11, e12, e22 = X11.entries(), X12.entries(), X22.entries()
    out = []
    for i in range(n):
        out += e11[i * n:(i + 1) * n] + e12[i * m:(i + 1) * m]
    for i in range(m):
        out += [e12[j * m + i] for j in range(n)] + e22[i * m:(i + 1) * m]
    return flint.arb_mat(n + m, n + m, out)


def rigorous_kyp_check(A: Any, B: Any, C: Any, D: Any, P: Any, *, strict: bool = True,
                       discrete: bool = False, eq_rtol: float = 1e-6, prec: int = 53) -> RigorousCheck:
    """Prove (or disprove) in ball arithmetic that ``P`` is a strict KYP certificate of ``(A, B, C, D)``.

    See the module docstring for exactly what is proved.

    Parameters
    ----------
    A, B, C, D : array_like
        The realization, as stored (floats, read as exact rationals).
    P : array_like
        The certificate (its symmetric part is used).
    strict : bool
        Whether the certificate claims SPR (True) or PR. A PR certificate can
        only be proved through the strict conditions (otherwise None).
    discrete : bool
        The discrete-time KYP inequality.
    eq_rtol : float
        ``D = 0``: the largest relative residual of ``P B = C'`` (entry by
        entry, against ``|P| |B| + |C'|``) for which an exact certificate
        near ``P`` is sought (default 1e-6); a residual that is provably
        larger makes ``P`` no certificate up to rounding: False.
    prec : int
        Working precision of the balls in bits (default 53).

    Returns
    -------
    RigorousCheck

    Raises
    ------
    ImportError
        python-flint is not installed (the extra ``lmispr[rigorous]``).

    Examples
    --------
    >>> r = rigorous_kyp_check([[-1.0, 0.0], [0.0, -2.0]], [[1.0], [1.0]], [[1.0, 1.0]], [[1.0]],
    ...                        [[1.0, 0.0], [0.0, 1.0]])
    >>> r.proved, r.reason
    (True, 'proved')
    """
    flint = require_flint()
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float)
    C = np.asarray(C, dtype=float)
    D = np.atleast_2d(np.asarray(D, dtype=float))
    P = np.atleast_2d(np.asarray(P, dtype=float))
    n = A.shape[0]
    B = B.reshape(n, -1)
    m = B.shape[1]
    C = C.reshape(m, n)
    if P.shape != (n, n) or D.shape != (m, m):
        raise ValueError(f"P must be {n} x {n} and D {m} x {m}, found {P.shape} and {D.shape}")
    for name, X in (("A", A), ("B", B), ("C", C), ("D", D), ("P", P)):
        if not np.all(np.isfinite(X)):
            raise ValueError(f"{name} must be finite")
    details: dict[str, Any] = {"n": n, "m": m, "prec": prec}
    old = flint.ctx.prec
    flint.ctx.prec = int(prec)
    try:
        out = _check(flint, A, B, C, D, P, discrete, details, float(eq_rtol), bool(strict))
        if out[0] is None and out[1].endswith("undecided") and n + m <= CHOLESKY_MAX_SIZE:
            flint.ctx.prec = max(int(prec), RETRY_PREC)
            details2: dict[str, Any] = {"n": n, "m": m, "prec": flint.ctx.prec, "_cholesky": True}
            out2 = _check(flint, A, B, C, D, P, discrete, details2, float(eq_rtol), bool(strict))
            details2.pop("_cholesky", None)
            details["retry"] = details2
            if out2[0] is not None:
                out = out2
    finally:
        flint.ctx.prec = old
    proved, reason = out
    if proved is not True and not strict and reason.endswith("undecided"):
        reason += " (a PR certificate is proved only through the strict conditions)"
    return RigorousCheck(proved, "proved" if proved is True else reason, details)


def _check(flint: Any, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, P: np.ndarray,
           discrete: bool, details: dict, eq_rtol: float, strict: bool) -> tuple[bool | None, str]:
    n, m = B.shape
    Aa, Ba, Ca, Da = (_arb_mat(flint, X) for X in (A, B, C, D))
    Pa = _arb_mat(flint, P)
    Ps = (Pa + Pa.transpose()) * flint.arb(0.5)
    R2 = Da + Da.transpose()
    if discrete or np.any(D != 0):
        if n:
            ok, why = _definite(flint, Ps, "P", details, negative=False)
            if ok is not True:
                return ok, why
        if discrete:
            PA = Ps * Aa
            M11 = Aa.transpose() * PA - Ps
            M12 = Aa.transpose() * Ps * Ba - Ca.transpose()
            M22 = Ba.transpose() * Ps * Ba - R2
        else:
            if m == 0:
                return None, "no_inputs"
            okD, _ = _definite(flint, R2, "feedthrough", details, negative=False)
            if okD is not True:
                return None, "feedthrough_not_definite"
            PA = Ps * Aa
            M11 = PA + PA.transpose()
            M12 = Ps * Ba - Ca.transpose()
            M22 = -R2
        M = _block(flint, M11, M12, M22)
        return _definite(flint, M, "kyp", details, negative=True, semi=not strict)
    # D = 0: the exact correction P~ = P_s + E with P~ B = C'
    if m == 0 or n < m:
        return None, "B_not_full_column_rank"
    if not _exact_cb_symmetric(B, C):
        details["cb"] = "CB is not exactly symmetric: no symmetric P satisfies P B = C'"
        return False, "cb_not_exactly_symmetric"
    Bt = Ba.transpose()
    try:
        G = (Bt * Ba).inv()
    except (ZeroDivisionError, ValueError):
        return None, "B_not_full_column_rank"
    R = Ca.transpose() - Ps * Ba
    # "near P": the residual must be small against the magnitudes of its terms, else P is not a
    # certificate up to rounding (a rigorous statement about the float P)
    scale = np.abs(P) @ np.abs(B) + np.abs(C.T)
    worst = 0.0
    for i, x in enumerate(R.entries()):
        sc = float(scale.flat[i])
        low = float(abs(x).lower())
        worst = max(worst, low / max(sc, 1e-300))
        if low > eq_rtol * sc:
            details["equality"] = {"relative_residual_lower": worst, "eq_rtol": eq_rtol}
            return False, "equality_residual_too_large"
    details["equality"] = {"relative_residual_lower": worst, "eq_rtol": eq_rtol}
    RG = R * G
    BG = Ba * G
    E = RG * Bt + BG * R.transpose() - BG * (Bt * R) * G * Bt
    Pt = Ps + E
    rad = max((float(x.rad()) for x in E.entries()), default=0.0)
    mag = max((abs(float(x.mid())) for x in E.entries()), default=0.0)
    details["correction"] = {"max_abs": mag, "max_radius": rad,
                             "relative_to_P": mag / max(float(np.max(np.abs(P))), 1e-300)}
    ok, why = _definite(flint, Pt, "P", details, negative=False)
    if ok is not True:
        return ok, why
    PA = Pt * Aa
    L = PA + PA.transpose()
    return _definite(flint, L, "lyapunov", details, negative=True, semi=not strict)


def rigorous_details_summary(check: RigorousCheck) -> str:
    """A one-line summary of the smallest Gershgorin bounds (for reports)."""
    parts = []
    for k, v in check.details.items():
        if isinstance(v, Mapping) and "gershgorin_lower" in v:
            parts.append(f"{k}: {v['gershgorin_lower']:.3g}")
    return f"{check.reason}; " + ", ".join(parts) if parts else check.reason



def _frequency_witness(flint: Any, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, w: float,
                       strict: bool) -> bool | None:
    """True when ``G(j w) + G(j w)^H`` is provably not positive definite (strict) or not PSD (PR)."""
    n, m = B.shape
    if not np.isfinite(w):
        R = D + D.T
        lam, V = np.linalg.eigh(R)
        q = _quadratic_form(flint, _arb_mat(flint, R), V[:, 0])
        return bool(q <= 0) if strict else bool(q < 0)
    Aa = flint.acb_mat(_arb_mat(flint, A))
    M = flint.acb_mat(n, n, [(flint.acb(0, w) if i == j else flint.acb(0)) - Aa[i, j]
                             for i in range(n) for j in range(n)])
    try:
        X = M.solve(flint.acb_mat(_arb_mat(flint, B)))
    except (ZeroDivisionError, ValueError):
        return None
    G = flint.acb_mat(_arb_mat(flint, C)) * X + flint.acb_mat(_arb_mat(flint, D))
    H = G + G.transpose().conjugate()
    Hm = np.array([complex(x.real.mid()) + 1j * float(x.imag.mid()) for x in H.entries()]).reshape(m, m)
    lam, V = np.linalg.eigh(0.5 * (Hm + Hm.conj().T))
    x = V[:, 0]
    xa = flint.acb_mat([[flint.acb(float(v.real), float(v.imag))] for v in x])
    q = (xa.transpose().conjugate() * H * xa)[0, 0].real
    return bool(q <= 0) if strict else bool(q < 0)


def rigorous_verify(cert: Any) -> bool | None:
    """``Certificate.verify(rigorous=True)``: True (proved), False (disproved) or None (undecided).

    CERTIFIED: :func:`rigorous_kyp_check` of ``cert.P`` on ``cert.system``
    (the stored floats read as exact rationals). REFUTED: a frequency
    witness (``evidence["omega"]``, continuous time; the Hermitian part
    there refutes SPR when not positive definite, PR when not PSD) is re-evaluated in complex
    ball arithmetic: ``G(j omega)`` from a rigorous solve of
    ``(j omega I - A) X = B``, and a float vector ``x`` with
    ``x^H (G + G^H) x`` provably ``<= 0`` (strict) or ``< 0`` (PR); other
    witnesses and INCONCLUSIVE verdicts give None.

    Examples
    --------
    >>> import control
    >>> from lmispr.certify import certify_spr
    >>> certify_spr(control.tf([1, 3], [1, 2, 5])).verify(rigorous=True)      # Re g(jw) < 0 for w > sqrt(15)
    True
    """
    flint = require_flint()
    s = cert.system
    verdict = getattr(cert.verdict, "value", cert.verdict)
    if verdict == "certified":
        if cert.P is None:
            return False
        return rigorous_kyp_check(s.A, s.B, s.C, s.D, cert.P, strict=bool(cert.strict),
                                  discrete=bool(s.is_discrete)).proved
    if verdict == "refuted" and not s.is_discrete:
        ev = cert.evidence
        if "omega" in ev:    # any refutation that carries a frequency: G + G^H there is the witness
            old = flint.ctx.prec
            flint.ctx.prec = 53
            try:
                out = _frequency_witness(flint, s.A, s.B, s.C, s.D, float(ev["omega"]), bool(cert.strict))
            finally:
                flint.ctx.prec = old
            return True if out else None
    return None
