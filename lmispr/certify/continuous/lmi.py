"""The KYP LMIs in cvxpy: the constraints (shared with the convex design routes) and the margin SDP.

The strict and non-strict certificates are defined in
:mod:`lmispr.certify.numerics.reduction`. cvxpy is imported lazily, inside the
functions that need it.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from ...systems import symmetrize
from ...memory import address_space_headroom as _address_space_headroom  # noqa: F401 - moved to lmispr.memory
from ...memory import memory_budget, physical_memory  # noqa: F401 - moved to lmispr.memory, re-exported here
from ..numerics.reduction import feedthrough_split

__all__ = [
    "spr_kyp_constraints",
    "pr_kyp_constraints",
    "LMIResult",
    "solve_kyp_lmi",
    "AUTO_LMI_SECONDS",
    "sdp_solvers",
    "check_solver",
    "DEFAULT_SOLVERS",
    "LMI_MEMORY_FRACTION",
    "physical_memory",
    "memory_budget",
    "lmi_resource_estimate",
    "dense_resource_estimate",
]


#: The solver chain used when ``solver=None``: Clarabel, then SCS.
DEFAULT_SOLVERS: tuple[str, ...] = ("CLARABEL", "SCS")


_SDP_CAPABLE = ("CLARABEL", "SCS", "CVXOPT", "MOSEK", "COPT", "SDPA")


def _sym(expr: Any) -> Any:
    return 0.5 * (expr + expr.T)


def _as_const_or_expr(X: Any) -> Any:
    import cvxpy as cp

    if isinstance(X, cp.Expression):
        return X
    return np.asarray(X, dtype=float)


def _kyp_blocks(P: Any, A: Any, B: Any, C: Any, D: Any | None, W: tuple[Any, Any] | None,
                null_dim: int | None) -> tuple[Any, Any | None, Any | None, Any | None]:
    """Return ``(L, E1, E2, R1)``: the Lyapunov block and the split off-diagonal/feedthrough blocks."""
    import cvxpy as cp

    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    C = _as_const_or_expr(C)
    L = _sym(P @ A + A.T @ P)
    E = P @ B - C.T
    if D is None:
        return L, None, E, None
    D = _as_const_or_expr(D)
    if W is None:
        if isinstance(D, cp.Expression):
            m = B.shape[1]
            W = (np.eye(m), np.zeros((m, 0)))
        else:
            sp = feedthrough_split(D, null_dim)
            W = (sp.W1, sp.W2)
    W1, W2 = (np.asarray(X, dtype=float) for X in W)
    R1 = _sym(W1.T @ (D + D.T) @ W1) if W1.shape[1] else None
    E1 = E @ W1 if W1.shape[1] else None
    E2 = E @ W2 if W2.shape[1] else None
    return L, E1, E2, R1


def spr_kyp_constraints(P: Any, A: Any, B: Any, C: Any, D: Any | None = None, *, margin: Any = 0.0,
                        W: tuple[Any, Any] | None = None, null_dim: int | None = None) -> list:
    """cvxpy constraints of the strict SPR KYP certificate, with margin ``margin``.

    The constraints are ``P >= margin I``, the equality ``(P B - C') W2 = 0``
    and ``-[[PA + A'P, (PB - C') W1], [., -W1'(D + D')W1]] >= margin I``
    (see the module docstring). They are affine in ``(P, C, D, margin)``
    jointly, so ``C``, ``D`` and ``margin`` may be cvxpy expressions (for
    example ``margin = t`` to maximise, or ``C`` a design variable with ``A``
    and ``B`` fixed, as in the fixed-pole convex design route). Every matrix
    in a semidefinite constraint is symmetrised explicitly.

    Parameters
    ----------
    P : cvxpy.Variable
        Symmetric ``n x n`` variable (``symmetric=True``).
    A, B : array_like
        Fixed ``n x n`` and ``n x m`` data.
    C : array_like or cvxpy.Expression
        ``m x n``.
    D : array_like or cvxpy.Expression, optional
        ``m x m``; None means ``D = 0`` (then the constraints are
        ``P >= margin I``, ``-(PA + A'P) >= margin I`` and ``P B = C'``).
    margin : float or cvxpy.Expression
        The strictness margin (0 gives the non-strict closure).
    W : tuple of arrays, optional
        ``(W1, W2)``: the range and null-space bases of ``D + D'``. By
        default they come from :func:`feedthrough_split` when ``D`` is
        numeric, and ``(I, empty)`` when ``D`` is an expression.
    null_dim : int, optional
        Passed to :func:`feedthrough_split`.

    Returns
    -------
    list of cvxpy.Constraint

    Examples
    --------
    >>> import cvxpy as cp, numpy as np
    >>> P = cp.Variable((1, 1), symmetric=True)
    >>> cons = spr_kyp_constraints(P, [[-1.0]], [[1.0]], [[2.0]], margin=1e-3)
    >>> _ = cp.Problem(cp.Minimize(cp.trace(P)), cons).solve(solver="CLARABEL")
    >>> round(float(P.value[0, 0]), 6)
    2.0
    """
    n = np.asarray(A).shape[0]
    eye = np.eye(n)
    L, E1, E2, R1 = _kyp_blocks(P, A, B, C, D, W, null_dim)
    cons = [P >> margin * eye]
    if E2 is not None:
        cons.append(E2 == 0)
    if E1 is None:
        cons.append(-L >> margin * eye)
    else:
        import cvxpy as cp

        r = R1.shape[0]
        M = cp.bmat([[L, E1], [E1.T, -R1]])
        cons.append(-_sym(M) >> margin * np.eye(n + r))
    return cons


def pr_kyp_constraints(P: Any, A: Any, B: Any, C: Any, D: Any | None = None, *, margin: Any = 0.0,
                       slack: Any = 0.0, W: tuple[Any, Any] | None = None, null_dim: int | None = None) -> list:
    """cvxpy constraints of the non-strict (PR) KYP certificate.

    ``P >= margin I``, ``(P B - C') W2 = 0`` and the compressed KYP matrix
    ``<= slack I`` (see :func:`spr_kyp_constraints` for the other
    arguments). A small positive ``slack`` gives the program strictly
    feasible points, which interior-point solvers need when the system is on
    the boundary of positive realness (weak SPR, zeros on the imaginary axis).

    Examples
    --------
    >>> import cvxpy as cp
    >>> P = cp.Variable((1, 1), symmetric=True)
    >>> cons = pr_kyp_constraints(P, [[0.0]], [[1.0]], [[1.0]], margin=0.5)
    >>> cp.Problem(cp.Minimize(0), cons).solve(solver="CLARABEL")
    0.0
    """
    n = np.asarray(A).shape[0]
    L, E1, E2, R1 = _kyp_blocks(P, A, B, C, D, W, null_dim)
    cons = [P >> margin * np.eye(n)]
    if E2 is not None:
        cons.append(E2 == 0)
    if E1 is None:
        cons.append(-L >> -slack * np.eye(n))
    else:
        import cvxpy as cp

        r = R1.shape[0]
        cons.append(-_sym(cp.bmat([[L, E1], [E1.T, -R1]])) >> -slack * np.eye(n + r))
    return cons


#: Default budget of the LMI: this fraction of the physical memory (the tolerance ``lmi_memory_fraction``).
LMI_MEMORY_FRACTION = 0.25

#: Interior-point SDP solvers: their memory grows like the square of the number of scalar unknowns.
_INTERIOR_POINT = ("CLARABEL", "CVXOPT", "MOSEK", "COPT", "SDPA")

#: Peak memory of cvxpy + Clarabel on the KYP SDP, in bytes per ``N^4`` (``N = n + r``, ``r`` the rank of
#: ``D + D'``), beyond the resident set after the imports. Measured by ``benchmarks/lmi_memory.py`` (one
#: subprocess per size, ``ru_maxrss``; collocated chains, ``D = 0`` and ``D = 0.01``): 48 to 52 B at ``N = 30``,
#: 40 to 41 at 40, 37 to 39 at 50, 34 to 35 at 60, 33 to 34 at 70, 32.6 at 80 (decreasing towards the
#: ``N^4`` term alone); ``n = 160`` (COMPleib EB6) then needs about 21 GB, as observed (22 GB). The
#: constant is the value measured at ``N = 30``, above every larger size: conservative.
_IP_BYTES_PER_N4 = 52.0

#: Below ``N = 30`` fixed costs dominate: a floor of this many bytes (the ``N = 20`` measurement rounded up).
_IP_BYTES_FLOOR = 32.0 * 2 ** 20

#: First-order solvers (SCS): the constraint matrix has ``O(N^3)`` nonzeros (each entry of ``P A`` sums ``n``
#: products), stored with indices and copied by cvxpy and the solver.
_FO_BYTES_PER_N3 = 400.0

#: Interior-point seconds per ``N^6`` (one dense factorisation of the ``N^2 / 2``-sized Schur complement per
#: iteration), from the same benchmark on a loaded machine (load average 10 to 17 on 2 cores): 0.74 s at
#: ``N = 30``, 3.6 at 40, 23 at 50, 36 at 60, 120 at 70, 246 at 80 (``9.4e-10 N^6``). Only for the
#: estimate in the evidence; ``time_limit`` is what stops the solver.
_IP_SECONDS_PER_N6 = 1e-9
#: SCS's setup (cvxpy's compilation and SCS's factorisation of its linear system) before the first iteration,
#: which no time limit interrupts, per ``N^6 d`` seconds, ``d`` the density of ``A``: measured with a dense ``A``
#: (``benchmarks``-style, one BLAS thread, load 2 to 3): 0.7 s at ``N = 61``, 4.9 at 101, 26.6 at 131, 174 at 201
#: (``4.9e-12 N^6`` at 101; conservative at 201). A solve whose setup estimate exceeds its time limit is not
#: started (status ``"too_slow"``).
_FO_SETUP_SECONDS_PER_N6 = 5e-12
#: ``certify_spr(method="auto")``: seconds per solver of the LMI fallback (tolerance ``auto_lmi_seconds``).
AUTO_LMI_SECONDS = 20.0

#: Multiplies every estimate before it is compared with the budget.
MEMORY_SAFETY = 1.5


#: Peak memory of the exact, invariant-subspace and sweep routes per ``n^2`` (dense ``n x n`` and ``2n x 2n``
#: factors: the Hamiltonian and its Schur vectors, the modal basis and its extended-precision residual, the
#: KYP check). Measured (subprocess, ru_maxrss beyond the imports, certify_spr then certify_pr of an SPR
#: system under a cond-100 similarity): 620 B at ``n = 200``, 443 at 400; 800 is used.
_DENSE_BYTES_PER_N2 = 800.0

#: Seconds per ``n^3`` of those routes: certify_spr at ``n = 1000`` took 54 s single-threaded at load 15
#: (``benchmarks/certify_invariance.py timing``); 6e-8 is used (evidence only).
_DENSE_SECONDS_PER_N3 = 6e-8


def dense_resource_estimate(n: int, m: int = 1) -> dict[str, float]:
    """Estimated peak memory (bytes, with the safety factor ``MEMORY_SAFETY``) and time of the routes without an SDP.

    Examples
    --------
    >>> e = dense_resource_estimate(1000)
    >>> bool(5e8 < e["bytes"] < 5e9), bool(e["seconds"] > 1)
    (True, True)
    """
    N = float(n + m)
    return {"bytes": MEMORY_SAFETY * max(_DENSE_BYTES_PER_N2 * N * N, _IP_BYTES_FLOOR),
            "seconds": _DENSE_SECONDS_PER_N3 * N ** 3}


def lmi_resource_estimate(n: int, r: int = 0, solver: str = "CLARABEL", density: float = 1.0) -> dict[str, float]:
    """Estimated peak memory (bytes, with the safety factor ``MEMORY_SAFETY``) and time (seconds) of the KYP LMI.

    ``n`` states, ``r`` the rank of ``D + D'`` (the KYP block is
    ``n + r``); the constants are measured (see the module constants and
    ``benchmarks/lmi_memory.py``). Interior-point solvers hold the dense
    scaling matrices of the semidefinite cones, ``(N (N + 1) / 2)^2`` numbers
    each, and the factorisation of their Schur complement: ``O(N^4)`` bytes.

    Examples
    --------
    >>> e = lmi_resource_estimate(160)
    >>> bool(20e9 < e["bytes"] < 60e9)          # COMPleib EB6: Clarabel reached 22 GB
    True
    >>> bool(lmi_resource_estimate(10)["bytes"] < 1e8)
    True
    """
    N = float(n + r)
    if str(solver).upper() in _INTERIOR_POINT:
        raw = max(_IP_BYTES_PER_N4 * N ** 4, _IP_BYTES_FLOOR)
        sec = _IP_SECONDS_PER_N6 * N ** 6
    else:
        raw = max(_FO_BYTES_PER_N3 * N ** 3, _IP_BYTES_FLOOR)
        sec = _FO_SETUP_SECONDS_PER_N6 * N ** 6 * min(max(float(density), 0.0), 1.0)     # the setup alone
    return {"bytes": MEMORY_SAFETY * raw, "seconds": sec, "N": N}


def sdp_solvers() -> tuple[str, ...]:
    """The installed cvxpy solvers that handle semidefinite constraints.

    Examples
    --------
    >>> "CLARABEL" in sdp_solvers()
    True
    """
    import cvxpy as cp

    inst = set(cp.installed_solvers())
    return tuple(s for s in _SDP_CAPABLE if s in inst)


def check_solver(solver: str | Sequence[str] | None) -> tuple[str, ...]:
    """Validate a solver name (or a chain of names) against ``cvxpy.installed_solvers()``.

    ``None`` gives :data:`DEFAULT_SOLVERS` restricted to what is installed.

    Raises
    ------
    ValueError
        If a name is not an installed SDP-capable solver; the message names
        the installed alternatives.

    Examples
    --------
    >>> check_solver("clarabel")
    ('CLARABEL',)
    >>> check_solver("NOPE")
    Traceback (most recent call last):
    ...
    ValueError: solver 'NOPE' is not an installed SDP solver; installed: CLARABEL, SCS, CVXOPT
    """
    avail = sdp_solvers()
    if solver is None:
        chain = tuple(s for s in DEFAULT_SOLVERS if s in avail)
        if not chain:
            raise ValueError(f"none of the default solvers {DEFAULT_SOLVERS} is installed; "
                             f"installed SDP solvers: {', '.join(avail) or 'none'}")
        return chain
    names = (solver,) if isinstance(solver, str) else tuple(solver)
    out = []
    for s in names:
        if not isinstance(s, str):
            raise TypeError(f"solver must be a string or a sequence of strings, found {type(s).__name__}")
        if s.upper() not in avail:
            raise ValueError(f"solver {s!r} is not an installed SDP solver; installed: {', '.join(avail)}")
        out.append(s.upper())
    return tuple(out)


def _solver_options(name: str, time_limit: float | None, user: Mapping[str, Any] | None) -> dict[str, Any]:
    opts: dict[str, Any]
    if name == "CLARABEL":
        opts = {"tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9, "tol_feas": 1e-9, "max_iter": 400}
        if time_limit is not None:
            opts["time_limit"] = float(time_limit)
    elif name == "SCS":
        opts = {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iters": 20000}
        if time_limit is not None:
            opts["time_limit_secs"] = float(time_limit)
    elif name == "CVXOPT":
        opts = {"abstol": 1e-9, "reltol": 1e-9, "feastol": 1e-9, "max_iters": 200}
    else:
        opts = {}
    if user:
        opts.update(user.get(name, user) if isinstance(user.get(name, None), Mapping) else
                    {k: v for k, v in user.items() if not isinstance(v, Mapping)})
    return opts


@dataclass(frozen=True)
class LMIResult:
    """The outcome of :func:`solve_kyp_lmi`.

    Attributes
    ----------
    P : numpy.ndarray or None
        The certificate candidate ``P / alpha`` for the data passed in (None
        when no solution was returned or ``alpha <= 0``).
    t : float
        The optimal margin ``t*`` (``nan`` without a solution).
    alpha : float
        The optimal homogenisation factor.
    status : str
        The cvxpy status of the last solver tried (``"solver_error"`` when it
        raised), lower case.
    solver : str
        The last solver tried.
    seconds : float
        Wall-clock time, including cvxpy's compilation.
    attempts : tuple of dict
        One ``{"solver", "status", "seconds", "t"}`` record per solver tried.
    """

    P: np.ndarray | None
    t: float
    alpha: float
    status: str
    solver: str
    seconds: float
    attempts: tuple[Mapping[str, Any], ...] = field(default_factory=tuple)


def solve_kyp_lmi(A: Any, B: Any, C: Any, D: Any | None = None, *, strict: bool = True,
                  null_dim: int | None = None, solver: str | Sequence[str] | None = None,
                  solver_options: Mapping[str, Any] | None = None, time_limit: float | None = None,
                  pr_slack: float = 1e-9, verbose: bool = False, memory_budget: float | None = None) -> LMIResult:
    """Maximise the KYP margin ``t`` by semidefinite programming.

    The homogenised program is

    ``maximise t`` subject to ``trace(P) <= n``, ``t <= alpha <= 1`` and
    :func:`spr_kyp_constraints` (``strict=True``) or
    :func:`pr_kyp_constraints` (``strict=False``, with slack
    ``pr_slack * alpha``) for ``(P, alpha C, alpha D)`` with margin ``t``.

    It is always feasible and bounded, the sign of ``t*`` does not depend on
    the scale of ``P``, and ``t* > 0`` gives the certificate ``P / alpha``.
    Pass well-scaled data (see :func:`lmispr.certify.numerics.realization.scale_realization`).
    Solvers are tried in turn until one returns ``"optimal"``.

    Parameters
    ----------
    A, B, C, D : array_like
        The (scaled) realization; ``D=None`` means ``D = 0``.
    strict : bool
        Strict SPR (default) or non-strict PR.
    null_dim : int, optional
        The null-space dimension of ``D + D'`` (default from
        :func:`feedthrough_split`).
    solver : str or sequence of str, optional
        A cvxpy solver name or a chain; default ``("CLARABEL", "SCS")``.
    solver_options : dict, optional
        Extra keyword arguments for the solver (or ``{"SCS": {...}}`` per solver).
    time_limit : float, optional
        Seconds per solver (passed to Clarabel and SCS).
    pr_slack : float
        Non-strict only: the slack of :func:`pr_kyp_constraints`, relative
        (default 1e-9; keep it well below the check's ``pr_rtol``).
    verbose : bool
        Solver output.
    memory_budget : float, optional
        Bytes. A solver whose :func:`lmi_resource_estimate` exceeds it is not
        run (its attempt has the status ``"too_large"`` and the estimate);
        when no solver fits, nothing is built and the status is
        ``"too_large"``. None: no limit.

    Returns
    -------
    LMIResult

    Examples
    --------
    >>> res = solve_kyp_lmi([[-1.0]], [[1.0]], [[1.0]])
    >>> res.status, bool(res.t > 0), round(float(res.P[0, 0]), 6)
    ('optimal', True, 1.0)
    """
    import cvxpy as cp

    chain = check_solver(solver)
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    C = np.asarray(C, dtype=float)
    n = A.shape[0]
    t0 = time.perf_counter()
    r = 0
    if D is not None:
        r = B.shape[1] - feedthrough_split(D, null_dim).null_dim
    fits, refused = [], []
    density = float(np.count_nonzero(A)) / max(n * n, 1)
    for name in chain:
        est = lmi_resource_estimate(n, r, name, density)
        if memory_budget is not None and est["bytes"] > memory_budget:
            refused.append({"solver": name, "status": "too_large", "seconds": 0.0, "t": float("nan"),
                            "memory_estimate": est["bytes"], "memory_budget": float(memory_budget),
                            "time_estimate": est["seconds"]})
        elif (str(name).upper() not in _INTERIOR_POINT and time_limit is not None
              and est["seconds"] > float(time_limit)):
            # a first-order solver's setup is not interrupted by its time limit: refuse what cannot start in time
            refused.append({"solver": name, "status": "too_slow", "seconds": 0.0, "t": float("nan"),
                            "memory_estimate": est["bytes"], "time_estimate": est["seconds"],
                            "time_limit": float(time_limit)})
        else:
            fits.append(name)
    if not fits:
        status = "too_slow" if all(a["status"] == "too_slow" for a in refused) else "too_large"
        return LMIResult(None, float("nan"), float("nan"), status, chain[0], time.perf_counter() - t0,
                         tuple(refused))
    chain = tuple(fits)
    P = cp.Variable((n, n), symmetric=True)
    t = cp.Variable()
    alpha = cp.Variable()
    Dexpr = None if D is None else alpha * np.asarray(D, dtype=float)
    W = None
    if D is not None:
        sp = feedthrough_split(D, null_dim)
        W = (sp.W1, sp.W2)
    if strict:
        cons = spr_kyp_constraints(P, A, B, alpha * C, Dexpr, margin=t, W=W)
    else:
        cons = pr_kyp_constraints(P, A, B, alpha * C, Dexpr, margin=t, slack=pr_slack * alpha, W=W)
    cons += [cp.trace(P) <= n, alpha >= t, alpha <= 1]
    prob = cp.Problem(cp.Maximize(t), cons)
    attempts = list(refused)
    status, name = "solver_error", chain[0]
    for name in chain:
        ts = time.perf_counter()
        try:
            with warnings.catch_warnings():
                # cvxpy warns on inaccurate solutions; the status is recorded and mapped instead
                warnings.simplefilter("ignore", UserWarning)
                prob.solve(solver=name, verbose=verbose, **_solver_options(name, time_limit, solver_options))
            status = str(prob.status).lower() if prob.status is not None else "unknown"
        except (cp.error.SolverError, ArithmeticError, ValueError) as exc:
            status = "solver_error"
            attempts.append({"solver": name, "status": status, "seconds": time.perf_counter() - ts,
                             "t": float("nan"), "error": f"{type(exc).__name__}: {exc}"[:300]})
            continue
        tval = float(t.value) if t.value is not None else float("nan")
        attempts.append({"solver": name, "status": status, "seconds": time.perf_counter() - ts, "t": tval})
        if status == "optimal":
            break
    Pv, tv, av = None, float("nan"), float("nan")
    if P.value is not None and alpha.value is not None and t.value is not None:
        tv, av = float(t.value), float(alpha.value)
        if av > 0 and np.all(np.isfinite(P.value)):
            Pv = symmetrize(np.asarray(P.value) / av)
    return LMIResult(Pv, tv, av, status, name, time.perf_counter() - t0, tuple(attempts))
