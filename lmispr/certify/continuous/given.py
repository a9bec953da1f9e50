"""Refining a strict certificate in the given coordinates, so that a plain double-precision check passes there.

The certifier builds ``P_w`` in its working realization (modal or Schur
coordinates, well conditioned) and maps it to the user's coordinates as
``P = T^-T P_w T^-1``. That ``P`` is a certificate of the given system (the
independent check says so), but a user's plain numpy check
(:func:`lmispr.certify.checks.plain.plain_kyp_margin`) forms ``P A + A' P`` in
double precision, and for a lightly damped structure in coordinates of
condition 1e2 to 1e4 the rounding of that product (of order
``u ||P|| ||A||``) can exceed the margin of ``P``, which the Riccati
construction makes small in the *working* metric only.

When that happens, or the certificate does not transfer (its working
margin is below the perturbation of the similarity, so that it proves SPR
only of a system within rounding of the given one), and the system is small
enough, :func:`refine_in_given` refines it in two steps. **1.** If it does not
transfer: the SDP below with the working metric ``I`` in place of ``T'T``,
kept if the independent check then finds ``certificate_transfers`` True.
**2.** If the plain check still fails: the semidefinite program, solved in
the working realization (where the data are well conditioned), that
maximises the margin in the **given** metric::

    max t   s.t.   P_w A_w + A_w' P_w  <=  -t T'T      (D = 0; P_w B_w = C_w')
                   [[P_w A_w + A_w' P_w, P_w B_w - C_w'], [., -(D + D')]]  <=  -t blkdiag(T'T, I)   (D + D' > 0)
                   S P_w S <= 2 c I                     (c: the largest eigenvalue of S P_w0 S)

(``S`` the Jacobi scaling of the first certificate ``P_w0``; ``T'T``
normalised in the scaled coordinates; with a floor ``+ f I`` on the working
margin when the result would lose ``certificate_transfers``), because ``-(P A + A' P) >= t I`` in
the given coordinates is ``-(P_w A_w + A_w' P_w) >= t T'T``. Each new ``P_w``
is polished so that ``P B = C'`` holds in both coordinate systems and must
pass the certifier's independent check
(:func:`lmispr.certify.checks.kyp.check_certificate`). The step-1 result is
kept if it gains ``certificate_transfers``; the step-2 result only if it
also passes the plain check in the given coordinates *in most summation
orders* (:func:`lmispr.certify.checks.plain.robust_plain_pass`: the given
order and at least 7/8 of 16 seeded permutations of the state, so that the
pass does not hang on how this machine's BLAS rounds), and keeps
``certificate_transfers`` True if the certificate had it. Otherwise the
certificate before that step is kept. ``evidence["given_refinement"]`` says
what was done (each SDP in ``tries``), with ``rounding_units``
(:func:`lmispr.certify.checks.plain.rounding_units`) before and after: the
margin in units of the rounding of the plain check itself.

**Solvers.** Clarabel (interior point, ``O(n^6)``: 0.3 s at n = 21, 5 s at
n = 42) is tried first up to ``GIVEN_REFINE_IP_FIRST_STATES = 30`` states;
above that SCS (first order; about 1 s at n = 103, 2.7 s at 153 and 8 s at
203 for a modal working realization) is tried first, with Clarabel as the
fallback up to 50 states. All attempts share ``given_refine_seconds``
(default 5 s), and only systems of at most ``given_refine_max_states``
(default 150) states are refined. A solver's answer is never trusted: the
checks above decide.

Measured (``python benchmarks/certify_invariance.py given --size full`` and
``python benchmarks/given_refinement.py``): the given-metric margin grows 10
to 200 times. It does not always clear the rounding noise: ``P`` is pinned,
to within the damping, by ``P B = C'`` and the lossless part of the dynamics,
so ``||P||`` (hence the noise) cannot be reduced, and for lightly damped
structures in coordinates of condition 1e3 the best margin found stays at
``rounding_units`` 1e-4 to 1e-2. Those certificates stay "below the
resolution" of a plain check; ``verify()`` checks them through the working
realization, and ``verify(rigorous=True)`` proves them for the stored floats
where that is possible (:mod:`lmispr.certify.checks.rigorous`).
"""

from __future__ import annotations

import time
import warnings
from typing import Any, Mapping

import numpy as np

from ...memory import memory_budget
from ...systems import StateSpaceData, symmetrize
from ..checks.kyp import check_certificate
from ..checks.plain import robust_plain_pass, rounding_units
from ..numerics.reduction import polish_equality
from .lmi import LMI_MEMORY_FRACTION, lmi_resource_estimate

__all__ = ["GIVEN_REFINE_MAX_STATES", "GIVEN_REFINE_SECONDS", "refine_in_given", "refine_solvers"]

#: The largest state dimension for which the given-coordinates refinement is attempted by default
#: (tolerance ``given_refine_max_states``; 0 switches it off). See ``benchmarks/given_refinement.py``:
#: Clarabel takes about 0.3 s at n = 21 and 5 s at n = 42, growing like n^6; SCS about 1 s at n = 103
#: (modal working realization, 220 MB).
GIVEN_REFINE_MAX_STATES = 150

#: Up to this many states the margin SDP is solved by Clarabel first (then SCS if Clarabel fails); above it
#: by SCS first (then Clarabel, only up to ``GIVEN_REFINE_CLARABEL_MAX_STATES``).
GIVEN_REFINE_IP_FIRST_STATES = 30

#: With ``certificate_transfers`` to keep, the SDP keeps a working margin of this many times the first
#: certificate's ``transfer_perturbation`` (at most its own margin): the perturbation grows with ``||P_w||``,
#: which the SDP's cap bounds by about twice the first one's.
TRANSFER_FLOOR_FACTOR = 3.0

#: SCS's iteration limit in the refinement. The refinements that converged on the corpus and the seeded
#: structures of 63 to 148 states took 175 to 825 iterations; those that did not ran into the time limit
#: after 2000 to 5000 (1 to 2.5 ms each at 60 to 100 states), so this bounds the cost of a hopeless one.
GIVEN_REFINE_SCS_ITERATIONS = 1500

#: The largest state dimension at which Clarabel (interior point, ``O(n^6)`` time) is tried at all.
GIVEN_REFINE_CLARABEL_MAX_STATES = 50

#: The time budget of the whole refinement (seconds), shared by all its SDPs (tolerance
#: ``given_refine_seconds``); SCS's iteration limit grows with it. When it runs out, the certificate of the
#: last accepted step (or the first one) is kept.
GIVEN_REFINE_SECONDS = 5.0


def _margin_sdp(work: StateSpaceData, metric: np.ndarray, P_w0: np.ndarray, zero_D: bool, seconds: float,
                solvers: tuple[str, ...] = ("CLARABEL", "SCS"), floor: float = 0.0
                ) -> tuple[np.ndarray | None, dict[str, Any]]:
    """The ``P_w`` maximising the margin in ``metric`` (None, with the solvers' statuses, when they all fail).

    ``metric`` is ``n x n``, in working coordinates (for the full KYP block it
    is extended by ``I`` on the inputs).
    ``floor`` keeps a margin in the working metric as well: the constraint is
    ``-K >= t metric + floor I`` (``K`` the working KYP matrix), which the first
    certificate satisfies with ``t >= 0`` when ``floor`` is at most its own
    working margin.

    The solvers are tried in turn, within ``seconds`` in all; the first that
    returns a positive margin wins (its result is judged by the checks of
    :func:`refine_in_given`, never trusted)."""
    import cvxpy as cp

    Aw, Bw, Cw, Dw = (np.asarray(x, dtype=float) for x in (work.A, work.B, work.C, work.D))
    n, m = Bw.shape
    sd = 1.0 / np.sqrt(np.maximum(np.abs(np.diag(P_w0)), 1e-300))
    W = np.outer(sd, sd)
    G = symmetrize(np.asarray(metric, dtype=float))      # the target metric in working coordinates
    if not (np.all(np.isfinite(G)) and np.all(np.isfinite(W)) and np.all(np.isfinite(P_w0))):
        return None, {"status": "metric or first certificate not finite"}
    g = float(np.linalg.norm(W * G, 2))                  # ... normalised in the Jacobi-scaled ones
    if not np.isfinite(g) or g <= 0:
        return None, {"status": "metric not finite"}
    Mw = G / g                                           # S Mw S has norm 1
    cap = float(np.linalg.eigvalsh(symmetrize(W * P_w0))[-1])
    X = cp.Variable((n, n), symmetric=True)
    t = cp.Variable()
    Pv = cp.multiply(W, X)
    L = Pv @ Aw + Aw.T @ Pv
    # the LMI congruence-scaled to unit diagonal at the first certificate (its terms span the decades of
    # the time scales): R' (-L) R >= t R' M R is the same constraint, better conditioned for the solver
    L0 = P_w0 @ Aw + Aw.T @ P_w0
    r = 1.0 / np.sqrt(np.maximum(np.abs(np.diag(L0)), 1e-300 + 1e-14 * float(np.max(np.abs(np.diag(L0))))))
    if zero_D:
        Rl = np.outer(r, r)
        cons = [cp.multiply(Rl, 0.5 * (L + L.T)) << -t * (Rl * Mw) - float(floor) * np.diag(r * r), Pv @ Bw == Cw.T]
    else:
        E = Pv @ Bw - Cw.T
        K = cp.bmat([[L, E], [E.T, -(Dw + Dw.T)]])
        Mf = np.block([[Mw, np.zeros((n, m))], [np.zeros((m, n)), np.eye(m)]])
        rd = np.concatenate([r, 1.0 / np.sqrt(np.maximum(np.abs(np.diag(Dw + Dw.T)), 1e-300))])
        Rl = np.outer(rd, rd)
        cons = [cp.multiply(Rl, 0.5 * (K + K.T)) << -t * (Rl * Mf) - float(floor) * np.diag(rd * rd)]
    cons.append(X << 2.0 * cap * np.eye(n))
    prob = cp.Problem(cp.Maximize(t), cons)
    attempts = []
    t_start = time.perf_counter()
    for name in solvers:
        left = float(seconds) - (time.perf_counter() - t_start)
        if left <= 0:
            break
        opts = ({"time_limit": left, "tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10, "max_iter": 300}
                if name == "CLARABEL" else {"time_limit_secs": left, "eps_abs": 1e-9, "eps_rel": 1e-9,
                                            "max_iters": int(GIVEN_REFINE_SCS_ITERATIONS
                                                             * max(1.0, left / GIVEN_REFINE_SECONDS))})
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")          # an inaccurate solution is judged by the checks below
                prob.solve(solver=name, **opts)
        except (cp.error.SolverError, ValueError, ArithmeticError) as exc:
            attempts.append({"solver": name, "status": f"solver error: {exc}"[:200],
                             "seconds": time.perf_counter() - t0})
            continue
        info = {"solver": name, "status": str(prob.status), "seconds": time.perf_counter() - t0,
                "t": float(t.value) if t.value is not None else float("nan")}
        attempts.append(info)
        if X.value is not None and t.value is not None and t.value > 0 and np.all(np.isfinite(X.value)):
            return symmetrize(W * X.value), dict(info, attempts=attempts)
    last = dict(attempts[-1]) if attempts else {"status": "no solver within the time limit"}
    return None, dict(last, attempts=attempts)


def refine_solvers(n: int) -> tuple[str, ...]:
    """The solvers tried, in order, for the ``n``-state margin SDP.

    Clarabel first up to ``GIVEN_REFINE_IP_FIRST_STATES`` (30) states; SCS
    first above, with Clarabel as the fallback up to
    ``GIVEN_REFINE_CLARABEL_MAX_STATES`` (50).

    Examples
    --------
    >>> refine_solvers(20), refine_solvers(42), refine_solvers(103)
    (('CLARABEL', 'SCS'), ('SCS', 'CLARABEL'), ('SCS',))
    """
    if n <= GIVEN_REFINE_IP_FIRST_STATES:
        return ("CLARABEL", "SCS")
    if n <= GIVEN_REFINE_CLARABEL_MAX_STATES:
        return ("SCS", "CLARABEL")
    return ("SCS",)


def refine_in_given(given: StateSpaceData, working: StateSpaceData | None, T: Any, P: Any, P_working: Any,
                    strict: bool, null_dim: int | None, tols: Mapping[str, float], *, keep_transfer: bool = False,
                    transfer: Mapping[str, float] | None = None, prove_transfer: Any = None
                    ) -> tuple[np.ndarray, np.ndarray | None, dict[str, Any], dict[str, Any] | None]:
    """A certificate that transfers and passes a plain check in the given coordinates, when one is found.

    Parameters
    ----------
    given, working : StateSpaceData
        The system as given and the certifier's working realization
        (``x_given = T x_working``); nothing is done without a working
        realization.
    T, P, P_working : array_like
        The similarity and the checked certificate in both coordinates.
    strict : bool
        Only strict certificates are refined.
    null_dim : int or None
        The dimension of the null space of ``D + D'`` the certificate was
        checked with (refined when 0, or when ``D = 0``; None: not known, not
        refined).
    tols : mapping
        The certifier's tolerances; ``given_refine_max_states`` bounds ``n``.
    keep_transfer : bool
        The first certificate has ``certificate_transfers`` True: a refined one
        must keep it (the working certificate then proves SPR of the given
        system with the similarity's error accounted for). When it is False,
        the margin in the *working* metric is maximised first, and that
        certificate replaces the first one if it passes the independent check
        with ``certificate_transfers`` True (then the given-metric step
        follows from it, and must keep it).
    transfer : mapping, optional
        The first certificate's ``transfer_margin`` and
        ``transfer_perturbation`` (evidence of the check). With
        ``keep_transfer``, a given-metric result that loses the transfer is
        solved again with a floor on the working margin (see
        :func:`_margin_sdp`): first
        ``min(transfer_margin, TRANSFER_FLOOR_FACTOR * transfer_perturbation)``,
        then ``transfer_margin``; the check decides.
    prove_transfer : callable, optional
        ``prove_transfer(P) -> bool``: a proof that ``P`` is a certificate of
        the given data (the ball-arithmetic check). When the first ``P``
        passes the plain check and only the transfer is missing, it is tried
        before the SDP, and a proof makes the SDP unnecessary.

    Returns
    -------
    P, P_working : numpy.ndarray
        The certificate to report (the refined one, or the inputs unchanged).
    record : dict
        ``evidence["given_refinement"]``: ``plain_before`` (did the first
        ``P`` pass the plain check; None when it was not run, because nothing
        could follow: no working realization, not strict, ``n`` over the
        limit), ``plain_fraction_before`` (the fraction of permuted summation
        orders in which it passes), ``attempted``, ``accepted``,
        ``rounding_units_before`` (:func:`lmispr.certify.checks.plain.rounding_units`),
        ``tries`` (one record per SDP: ``goal``, ``floor``, ``solver``,
        ``rounding_units_after``, ``plain_lmax_after``,
        ``plain_fraction_after``, ``accepted`` or ``rejected``), ``seconds``
        in all; for an accepted refinement the accepted try's fields at the
        top level, for a rejected one ``rejected`` and ``last_try``; or why it
        was not attempted (``not_attempted``).
    check : dict or None
        The independent check's ``(margins, info)`` of the accepted
        certificate (None when the first one is kept).

    Examples
    --------
    >>> from lmispr.systems import as_statespace_data
    >>> s = as_statespace_data(([[-1.0]], [[1.0]], [[2.0]]))
    >>> P, Pw, rec, chk = refine_in_given(s, None, None, [[2.0]], None, True, 1, {})
    >>> rec["plain_before"], rec["attempted"], rec["not_attempted"]
    (None, False, 'no working realization (P was built in the given coordinates)')
    """
    P = np.asarray(P, dtype=float)
    rec: dict[str, Any] = {"plain_before": None, "attempted": False, "accepted": False}
    n = given.nstates
    max_n = int(tols.get("given_refine_max_states", GIVEN_REFINE_MAX_STATES))
    zero_D = bool(np.all(np.asarray(given.D) == 0))
    why = None
    # the structural reasons first: the plain check itself costs O(n^3), not spent where nothing follows
    if working is None or T is None or P_working is None or null_dim is None:
        why = "no working realization (P was built in the given coordinates)"
    elif not strict:
        why = "only strict certificates are refined"
    elif not (zero_D or null_dim == 0):
        why = "D + D' is singular but not zero"
    elif n > max_n:
        why = f"n = {n} > given_refine_max_states = {max_n}"
    else:
        before = robust_plain_pass(given.A, given.B, given.C, given.D, P)
        rec.update(plain_before=bool(before.passes), plain_lmax_before=before.given.lmax_kyp,
                   plain_fraction_before=before.fraction)
        if before.passes and keep_transfer:
            why = "the certificate passes the plain check"
        elif before.passes and prove_transfer is not None and prove_transfer(P):
            why = "the certificate passes the plain check, and its transfer is proved"
        else:
            rec["rounding_units_before"] = rounding_units(given, P, working, T, P_working)
            budget = memory_budget(tols.get("lmi_memory_fraction", LMI_MEMORY_FRACTION))
            r = 0 if zero_D else given.ninputs
            solvers = tuple(s for s in refine_solvers(n + r) if lmi_resource_estimate(n, r, s)["bytes"] <= budget)
            if not solvers:
                need = lmi_resource_estimate(n, r, "SCS")["bytes"]
                why = (f"the SDP needs about {need / 2**30:.2g} GiB, over the budget of "
                       f"{budget / 2**30:.2g} GiB")
    if why is not None:
        rec["not_attempted"] = why
        return P, P_working, rec, None
    rec["attempted"] = True
    T = np.asarray(T, dtype=float)
    # the given metric: -(P A + A' P) >= t I in the given coordinates is -(P_w A_w + A_w' P_w) >= t T'T. (The
    # metric of the check's own rounding, K' diag(w) K with w the row sums of rounding_units' N, was tried instead: it raises
    # rounding_units further but passed the plain check less often on the invariance corpus; the computed
    # eigenvalue's error is the rounding seen by its eigenvector, not the worst case over all directions.)
    metric = T.T @ T
    seconds = float(tols.get("given_refine_seconds", GIVEN_REFINE_SECONDS))
    t_start = time.perf_counter()
    try:
        Ti = np.linalg.inv(T)
    except np.linalg.LinAlgError:
        rec["rejected"] = "the similarity T is singular"
        return P, P_working, rec, None
    tries: list[dict[str, Any]] = []
    rec["tries"] = tries
    P_w0 = np.asarray(P_working, dtype=float)
    gained = None

    def left() -> float:
        return seconds - (time.perf_counter() - t_start)

    # stage 1, when the first certificate does not transfer: the largest margin in the *working* metric, which
    # is what certificate_transfers compares with the similarity's perturbation
    if not keep_transfer:
        out = _one_refinement(given, working, T, Ti, np.eye(n), P_w0, zero_D, left(), solvers, 0.0, strict,
                              null_dim, tols, need_transfer=True, need_plain=bool(rec["plain_before"]))
        out[2]["goal"] = "certificate_transfers"
        tries.append(out[2])
        if out[2].get("accepted"):
            gained = out
            keep_transfer = True
            transfer = {k: out[3]["info"][k] for k in ("transfer_margin", "transfer_perturbation")
                        if k in out[3]["info"]}
            P_w0 = out[1]
            if out[2].get("plain_after_passes"):
                return _finish(rec, out, t_start)
    # stage 2: the largest margin in the given metric, with floors of the working margin: none first; if the
    # result loses certificate_transfers, part of the current certificate's working margin, then all of it
    floors = [] if rec["plain_before"] else [0.0]      # a first P that passes came here only for the transfer
    if floors and keep_transfer and transfer:
        m0, mv = (float(transfer.get(k, np.nan)) for k in ("transfer_margin", "transfer_perturbation"))
        if np.isfinite(m0) and np.isfinite(mv) and m0 > 0:
            floors += sorted({min(m0, TRANSFER_FLOOR_FACTOR * max(mv, 0.0)), m0} - {0.0})
    for floor in floors:
        if left() <= 0:
            break
        out = _one_refinement(given, working, T, Ti, metric, P_w0, zero_D, left(), solvers, floor, strict,
                              null_dim, tols, need_transfer=keep_transfer, need_plain=True)
        out[2]["goal"] = "plain check"
        tries.append(out[2])
        if out[2].get("accepted"):
            return _finish(rec, out, t_start)
        if not out[2].get("lost_transfer"):
            break                                   # a floor only helps a lost transfer
    if gained is not None:
        return _finish(rec, gained, t_start)
    if tries:
        rec["rejected"] = tries[-1].get("rejected", "")
        rec["last_try"] = tries[-1]
    else:
        rec["rejected"] = f"no time left for an SDP (given_refine_seconds = {seconds:g})"
    rec["seconds"] = time.perf_counter() - t_start
    return P, P_working, rec, None


def _finish(rec: dict[str, Any], out: tuple, t_start: float) -> tuple:
    """The record of an accepted refinement, and what :func:`refine_in_given` returns for it."""
    rec.update({k: v for k, v in out[2].items() if k not in ("floor", "goal", "rejected", "lost_transfer")})
    rec["accepted"] = True
    rec["seconds"] = time.perf_counter() - t_start
    return out[0], out[1], rec, out[3]


def _one_refinement(given: StateSpaceData, working: StateSpaceData, T: np.ndarray, Ti: np.ndarray,
                    metric: np.ndarray, P_w0: np.ndarray, zero_D: bool, seconds: float, solvers: tuple[str, ...],
                    floor: float, strict: bool, null_dim: int, tols: Mapping[str, float], *,
                    need_transfer: bool, need_plain: bool
                    ) -> tuple[np.ndarray | None, np.ndarray | None, dict[str, Any], dict[str, Any] | None]:
    """One margin SDP with a working-margin ``floor``, its result checked: ``(P, P_w, record, check)``.

    Accepted when the independent check passes, ``certificate_transfers`` is
    True (if ``need_transfer``; otherwise ``lost_transfer`` is set in the
    record) and the plain check passes in most summation orders (if
    ``need_plain``)."""
    rec: dict[str, Any] = {"floor": floor}
    Pw_new, info = _margin_sdp(working, metric, P_w0, zero_D, seconds, solvers, floor)
    rec["solver"] = info
    if Pw_new is None:
        rec["rejected"] = "the margin SDP returned no positive margin"
        return None, None, rec, None
    Pw_new = polish_equality(Pw_new, working, null_dim)
    P_new = polish_equality(symmetrize(Ti.T @ Pw_new @ Ti), given, null_dim)
    rec["rounding_units_after"] = rounding_units(given, P_new, working, T, Pw_new)
    # the independent check and the transfer first: they do not depend on how the rounding of a plain check
    # falls, so which floor is tried next does not either
    ok, margins, chk = check_certificate(given, P_new, strict, null_dim, tols, working=working, T=T,
                                         P_working=Pw_new)
    if not ok:
        rec["rejected"] = "the refined P failed the independent check: " + "; ".join(chk.get("failures", []))[:300]
        return None, None, rec, None
    if need_transfer and not chk.get("certificate_transfers", False):
        rec["rejected"] = ("the refined working certificate does not transfer to the given system "
                           "(certificate_transfers would be False)")
        rec["lost_transfer"] = True
        return None, None, rec, None
    after = robust_plain_pass(given.A, given.B, given.C, given.D, P_new)
    rec["plain_lmax_after"] = after.given.lmax_kyp
    rec["plain_fraction_after"] = after.fraction
    rec["plain_after_passes"] = bool(after.passes)
    if need_plain and not after.passes:
        rec["rejected"] = ("the refined P does not pass the plain check either" if not after.given.passes else
                           f"the refined P passes the plain check in only {after.fraction:.0%} of the summation "
                           "orders tried (a pass by chance)")
        return None, None, rec, None
    rec["accepted"] = True
    return P_new, Pw_new, rec, {"margins": margins, "info": chk}
