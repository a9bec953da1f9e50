"""Energy certificates of second-order models: PR and SPR of ``M q'' + D q' + K q = B u``, sparse.

For the collocated rate output ``y = B' q' + Dff u`` (``Cv = B'``, ``Cq =
0``) the total energy ``V = (q' K q + q'' M q') / 2`` is a storage function:
along solutions ``dV/dt = y'u - q'' D_s q' - u' Dff_s u`` (``X_s`` the
symmetric part), so ``M > 0``, ``K >= 0``, ``D_s >= 0`` and ``Dff_s >= 0``
make the model passive (PR). In the state ``x = [q; q']`` the KYP matrix is
``P = blkdiag(K, M)``: ``PA + A'P = blkdiag(0, -2 D_s)`` and ``PB = C'``
hold *identically* (they are exact cancellations, no rounding), so the
certificate reduces to the three sparse definiteness tests of
:mod:`lmispr.certify.structure.definiteness`; ``P`` is stored as the
:class:`EnergyStorage` of its two sparse blocks, never as a dense ``2N x
2N`` matrix.

Rigid-body modes (``K q = 0``) are handled exactly: the positions in the
kernel of ``K`` are the kernel of ``P``; that subspace is ``A``-invariant
(``A [q_r; 0] = 0``) and unobservable (``C [q_r; 0] = Cq q_r = 0``), so the
storage is positive definite on the quotient by it and the dissipation
equality holds there. With a position loop ``u = -Kp B' q + u'`` the
stiffness becomes ``K + B Kp B'`` (the "shift" that makes ``P > 0``), see
:func:`lmispr.certify.loop.certify_loop`.

*Semidefiniteness in floating point.* A stiffness matrix of a slender
structure can be positive definite with a scaled smallest eigenvalue below
the rounding resolution (a cantilever of 5,000 Hermite elements: about
1e-15), so its definiteness cannot be decided in double precision. PR only
needs ``K >= 0`` and ``D_s >= 0``: they are proved to the non-strict slack
``pr_rtol`` of :func:`lmispr.certify_pr` (scaled ``lambda_min >= -(pr_rtol +
delta)``, the same slack the dense PR certificate allows in its KYP
inequality); ``M > 0`` is always required strictly. ``evidence`` records
which matrices were proved definite and which only semidefinite to the
slack.

*SPR* (``certify_spr``) needs ``A`` Hurwitz and ``G(jw) + G(jw)^H > 0`` for
all ``w``. With ``K > 0`` and ``D_s > 0`` proved strictly, ``A`` is Hurwitz
(``V`` is a strict Lyapunov function modulo LaSalle: ``dV = -q'' D_s q' =
0`` forces ``q' = 0`` and then ``K q = 0``). Then ``G + G^H >= Dff + Dff' >
0`` when ``Dff_s > 0`` is decided, so the model is SPR (the argument is
recorded; ``P`` is the PR storage, not a strict KYP matrix). ``G(0) =
Dff`` exactly (the static velocity is zero), so a singular ``Dff_s`` is
REFUTED at ``omega = 0`` (reason ``hermitian_part_singular_at_dc``); a
rigid-body mode or an undamped mode (an eigenvector of ``(K, M)`` in the
kernel of ``D_s``, found by the shift-invert eigensolver and checked by its
residuals) is REFUTED as ``not_hurwitz``; an undecidable ``K > 0`` or ``D_s
> 0`` is INCONCLUSIVE with the reason.

*Non-collocated models* go to the exact dense certifier on the first-order
form when ``2N <= dense_max_states`` (default 400); larger ones are
refuted by a frequency witness from sparse solves
(:mod:`lmispr.certify.structure.witness`) or else INCONCLUSIVE.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any, Mapping

import numpy as np
import scipy.sparse as sp

from ..certificate import Certificate
from ..numerics.verdict import Verdict
from .definiteness import ORDERINGS, DefinitenessTest, check_definite, check_semidefinite

__all__ = ["EnergyStorage", "StructureCertificate", "certify_second_order", "energy_tests", "prove_definite",
           "DENSE_MAX_STATES"]

#: Non-collocated (or otherwise not energy-certifiable) models up to this many states use the dense certifier.
DENSE_MAX_STATES = 400
_U = np.finfo(float).eps / 2


@dataclass(frozen=True, eq=False)
class EnergyStorage:
    """The KYP matrix ``P = blkdiag(K_eff, M)`` of the energy storage, stored as its sparse blocks.

    ``x' P x = q' K_eff q + q'' M q'`` with ``x = [q; q']`` (twice the
    energy); ``K_eff = K + B Kp B'`` with a position loop (``Kp`` None:
    ``K_eff = K``). Use :meth:`quadratic` or :meth:`matvec`; :meth:`toarray`
    refuses beyond ``max_dense`` states.
    """

    K: sp.csc_matrix
    M: sp.csc_matrix
    Kp: np.ndarray | None = None
    definite: bool | None = None

    @property
    def shape(self) -> tuple[int, int]:
        n = 2 * self.K.shape[0]
        return (n, n)

    def matvec(self, x: np.ndarray) -> np.ndarray:
        """``P x``."""
        N = self.K.shape[0]
        x = np.asarray(x)
        return np.concatenate([self.K @ x[:N], self.M @ x[N:]])

    def quadratic(self, x: np.ndarray) -> float:
        """``x' P x``."""
        return float(np.asarray(x) @ self.matvec(x))

    def toarray(self, max_dense: int = 4000) -> np.ndarray:
        """The dense ``P`` (only for ``2N <= max_dense``)."""
        n = self.shape[0]
        if n > max_dense:
            raise MemoryError(f"EnergyStorage.toarray: a dense {n} x {n} P needs {8 * n * n / 1e9:.2f} GB; "
                              f"use matvec / quadratic")
        return sp.block_diag([self.K, self.M]).toarray()

    def describe(self) -> dict[str, Any]:
        return {"form": "blkdiag(K + B Kp B', M)" if self.Kp is not None else "blkdiag(K, M)",
                "n": self.shape[0], "nnz_K": int(self.K.nnz), "nnz_M": int(self.M.nnz),
                "Kp": None if self.Kp is None else np.asarray(self.Kp).tolist(), "positive_definite": self.definite}


@dataclass(frozen=True, eq=False)
class _SystemView:
    """What a :class:`StructureCertificate` shows as ``system``: sizes only (the matrices are in ``model``)."""

    nstates: int
    ninputs: int
    noutputs: int
    dt: None = None

    @property
    def is_discrete(self) -> bool:
        return False


@dataclass(frozen=True, eq=False)
class StructureCertificate(Certificate):
    """A :class:`~lmispr.certify.Certificate` of a :class:`~lmispr.plants.second_order.SecondOrderModel`.

    ``system`` is a size-only view (``nstates = 2N``); ``model`` is the
    model; ``P`` is None and ``storage`` the :class:`EnergyStorage` (sparse
    blocks) when CERTIFIED by the energy argument; ``tests`` the
    :class:`~lmispr.certify.structure.definiteness.DefinitenessTest` of each
    matrix. :meth:`verify` re-runs the definiteness tests with an
    independent factorization (another ordering), the exact structural
    identities, or the refutation witness.
    """

    model: Any = None
    storage: EnergyStorage | None = None
    tests: Mapping[str, DefinitenessTest] = field(default_factory=dict)

    def verify(self, rtol: float | None = None, *, eq_rtol: float | None = None,
               pr_rtol: float | None = None) -> bool:
        """Independent re-check with sparse factorizations (see the class docstring).

        Examples
        --------
        >>> from lmispr import certify_pr
        >>> from lmispr.plants import fe_beam
        >>> c = certify_pr(fe_beam(50))
        >>> c.verdict.value, c.verify()
        ('certified', True)
        """
        from .witness import recheck_witness

        model = self.model
        if model is None:
            return False
        slack = self._tol("pr_rtol", pr_rtol)
        if self.verdict is Verdict.CERTIFIED:
            if self.storage is None:
                return False
            return bool(_recheck_energy(model, self.storage, self.strict, slack, self.evidence))
        if self.verdict is Verdict.REFUTED:
            return bool(recheck_witness(model, self.evidence, self.strict, dict(self.tolerances)))
        return False

    def to_dict(self) -> dict[str, Any]:
        """JSON-able: the verdict, evidence, tests and the model's summary (not its matrices)."""
        from ..certificate import _to_json

        return {"verdict": self.verdict.value, "strict": bool(self.strict), "method": self.method,
                "system": {"n": int(self.system.nstates), "m": int(self.system.ninputs), "second_order": True},
                "model": _to_json(self.model.summary()) if self.model is not None else None,
                "P": None, "storage": None if self.storage is None else _to_json(self.storage.describe()),
                "tests": {k: _to_json(v.to_dict()) for k, v in self.tests.items()},
                "margins": _to_json(self.margins), "evidence": _to_json(self.evidence),
                "solver": _to_json(self.solver), "tolerances": _to_json(self.tolerances),
                "seconds": float(self.seconds)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], model: Any = None) -> "StructureCertificate":
        """Inverse of :meth:`to_dict`. The dict holds no matrices: pass ``model`` to make :meth:`verify` work.

        ``model`` must match the recorded summary (name, sizes, nonzeros),
        else ValueError. Without it the storage is not rebuilt and
        ``verify()`` returns False.

        Examples
        --------
        >>> import json
        >>> from lmispr import certify_pr
        >>> from lmispr.certify import Certificate
        >>> from lmispr.plants import fe_beam
        >>> m = fe_beam(40)
        >>> d = json.loads(json.dumps(certify_pr(m).to_dict()))
        >>> c = Certificate.from_dict(d)
        >>> type(c).__name__, c.verdict.value, c.verify()
        ('StructureCertificate', 'certified', False)
        >>> StructureCertificate.from_dict(d, model=m).verify()
        True
        """
        from ..certificate import _from_json

        sd = d["system"]
        n, m_in = int(sd["n"]), int(sd["m"])
        summ = _from_json(d.get("model")) if d.get("model") is not None else None
        if model is not None and summ is not None:
            mine = _from_json(_to_json_local(model.summary()))
            for k in ("name", "n_dof", "n_inputs", "nnz", "collocated"):
                if mine.get(k) != summ.get(k):
                    raise ValueError(f"model does not match the certificate: {k} is {mine.get(k)!r}, the "
                                     f"certificate records {summ.get(k)!r}")
        tests = {}
        fields = set(DefinitenessTest.__dataclass_fields__) - {"witness"}
        for k, v in dict(d.get("tests") or {}).items():
            v = _from_json(dict(v))
            tests[k] = DefinitenessTest(**{f: v[f] for f in fields if f in v})
        storage = None
        st = d.get("storage")
        if st is not None and model is not None:
            Kp = None if st.get("Kp") is None else np.asarray(st["Kp"], dtype=float)
            storage = EnergyStorage(_k_eff(model, Kp), model.sparse("M"), Kp=Kp, definite=st.get("positive_definite"))
        return cls(verdict=Verdict(d["verdict"]), strict=bool(d["strict"]), method=str(d["method"]),
                   system=_SystemView(n, m_in, m_in), P=None,  # type: ignore[arg-type]
                   margins=_from_json(dict(d.get("margins") or {})), evidence=_from_json(dict(d.get("evidence") or {})),
                   solver=_from_json(dict(d.get("solver") or {})), tolerances=_from_json(dict(d.get("tolerances") or {})),
                   seconds=float(d.get("seconds", 0.0)), model=model, storage=storage, tests=tests)

    def __repr__(self) -> str:
        return (f"StructureCertificate(verdict={self.verdict.value!r}, strict={self.strict}, "
                f"n_dof={self.system.nstates // 2}, m={self.system.ninputs}, reason={self.reason!r}, "
                f"seconds={self.seconds:.3g})")


Certificate.register_dict_kind("second_order", StructureCertificate)


def _to_json_local(x: Any) -> Any:
    from ..certificate import _to_json

    return _to_json(x)


def _sym(X: Any) -> sp.csc_matrix:
    X = sp.csc_matrix(X)
    return ((X + X.T) * 0.5).tocsc()


def _dff_eigs(Dff: np.ndarray) -> tuple[float, float]:
    """``(lambda_min(Dff + Dff'), rounding bound)``."""
    S = Dff + Dff.T
    lam = float(np.linalg.eigvalsh(S)[0]) if S.size else math.inf
    m = S.shape[0]
    bound = 4 * (m + 2) * _U * float(np.linalg.norm(S, 2)) if S.size else 0.0
    return lam, bound


def _k_eff(model: Any, Kp: np.ndarray | None) -> sp.csc_matrix:
    K = model.sparse("K")
    if Kp is None:
        return K
    B = model.sparse("B")
    return (K + B @ sp.csc_matrix(np.asarray(Kp, dtype=float)) @ B.T).tocsc()


def _keff_rounding(model: Any, Kp: np.ndarray) -> float:
    """A bound on ``||S (fl(K + B Kp B') - (K + B Kp B')) S||_2``, ``S = diag(fl(K_eff))^-1/2`` (for the double test)."""
    K = model.sparse("K")
    B = model.sparse("B")
    Ke = _k_eff(model, Kp)
    m = B.shape[1]
    W = (abs(B) @ sp.csc_matrix(np.abs(np.asarray(Kp, dtype=float))) @ abs(B).T + abs(K)).tocsc()
    g = (m + 3) * _U / (1 - (m + 3) * _U)
    dg = Ke.diagonal()
    s = np.where(dg > 0, 1.0 / np.sqrt(np.where(dg > 0, dg, 1.0)), 0.0)
    # symmetric nonnegative: ||.||_2 <= ||.||_inf
    return float(g * np.max(s * (W @ s))) * (1 + 8 * _U) if W.shape[0] else 0.0


def prove_definite(X: Any, name: str, ordering: str = ORDERINGS[0], *, raw: Any = None, symmetrize: bool = False,
                   low_rank: tuple[Any, Any] | None = None, extra_delta: float = 0.0, extended: bool = True
                   ) -> DefinitenessTest:
    """``X > 0`` by the double-precision test, and, when that is undecided, by the extended-precision one.

    ``X`` is the (possibly rounded) matrix of the double test; ``raw``,
    ``symmetrize`` and ``low_rank`` define the exact matrix of the extended
    test (:func:`~lmispr.certify.structure.extended.check_definite_extended`),
    by default ``X`` itself. ``ORDERINGS[1]`` (the ``verify()`` ordering)
    selects the extended route's other profile ordering. Without python-flint
    the double result is returned (the reason says so).

    Examples
    --------
    >>> import scipy.sparse as sp
    >>> T = sp.diags([[-1.0] * 4999, [2.0] * 5000, [-1.0] * 4999], [-1, 0, 1], format="lil")
    >>> T[0, 0], T[4999, 4999] = 1.0, 1.0 + 2.0 ** -52      # lambda_min ~ 4e-20
    >>> check_definite(T, "T").holds, prove_definite(T, "T").holds
    (None, True)
    """
    from .extended import EXTENDED_ORDERINGS, check_definite_extended, extended_available

    t = check_definite(X, name, ordering=ordering, extra_delta=extra_delta)
    if t.holds is not None or not extended or t.reason.startswith("not attempted"):
        return t                 # (a refusal for memory: the extended profile factorization is larger still)
    if not extended_available():
        return replace(t, reason=t.reason + "; the extended-precision route needs python-flint (lmispr[rigorous])")
    eo = EXTENDED_ORDERINGS[1] if ordering == ORDERINGS[1] else EXTENDED_ORDERINGS[0]
    src = X if raw is None else raw
    if low_rank is not None:
        # K > 0 and Kp_s > 0 give K + B Kp_s B' > 0 without the low-rank term's fill in the profile
        kp = np.atleast_2d(np.asarray(low_rank[1], dtype=float))
        tkp = check_definite_extended(kp, "Kp", symmetrize=True)
        if tkp.holds is True:
            t0 = check_definite_extended(src, name, symmetrize=symmetrize, ordering=eo)
            if t0.holds is True:
                return replace(t0, reason=f"{name} without the position loop: {t0.reason}; Kp_s > 0 proved, so "
                                          f"{name} + B Kp_s B' > 0 (double precision undecided: {t.reason})",
                               seconds=t.seconds + t0.seconds + tkp.seconds)
    te = check_definite_extended(src, name, symmetrize=symmetrize, low_rank=low_rank, ordering=eo)
    if te.holds is None:
        return replace(te, reason=f"double precision: {t.reason}; {te.reason}", seconds=t.seconds + te.seconds)
    return replace(te, reason=f"{te.reason} (double precision undecided: {t.reason})", seconds=t.seconds + te.seconds)


def energy_tests(model: Any, strict: bool, slack: float, *, Kp: np.ndarray | None = None,
                 ordering: str = ORDERINGS[0], extended: bool = True) -> dict[str, DefinitenessTest]:
    """The definiteness tests of the energy certificate: ``M > 0``; ``K_eff``, ``D_s``: definite or to ``slack``.

    Each is tried strictly first, in double precision and then (when
    undecided and ``extended``) in extended precision for the stored data:
    ``K_eff = K + B Kp B'`` and ``D_s = (D + D') / 2`` are formed exactly
    there. For ``strict=False`` an undecided ``K_eff`` or ``D_s`` is then
    tested semidefinite to ``slack`` (the PR convention; the test's ``kind``
    records it).
    """
    out = {"M": prove_definite(model.sparse("M"), "M", ordering, extended=extended)}
    Ke = _k_eff(model, Kp)
    D = model.sparse("D")
    Ds = _sym(D)
    d_sym = (abs(D - D.T).max() if D.nnz else 0.0) == 0.0
    k_args: dict[str, Any] = {"raw": model.sparse("K")}
    if Kp is not None:
        k_args.update(low_rank=(model.sparse("B"), np.asarray(Kp, dtype=float)), extra_delta=_keff_rounding(model, Kp))
    d_args: dict[str, Any] = {"raw": D, "symmetrize": not d_sym}
    for nm, X, args in (("K", Ke, k_args), ("D", Ds, d_args)):
        t = prove_definite(X, nm, ordering, extended=extended, **args)
        if t.holds is not True and not strict:
            t2 = check_semidefinite(X, nm, slack, ordering=ordering)
            t = t2 if t2.holds is not None or t.holds is None else t
        out[nm] = t
    return out


def _recheck_energy(model: Any, storage: EnergyStorage, strict: bool, slack: float, evidence: Mapping[str, Any]
                    ) -> bool:
    """The independent check of a CERTIFIED energy certificate."""
    if not model.collocated:
        return False
    Kp = storage.Kp
    # the storage must be the model's own blocks
    Ke = _k_eff(model, Kp)
    if (abs(storage.K - Ke).max() if Ke.nnz else 0.0) != 0.0 or abs(storage.M - model.sparse("M")).max() != 0.0:
        return False
    tests = energy_tests(model, strict, slack, Kp=Kp, ordering=ORDERINGS[1])
    if tests["M"].holds is not True:
        return False
    if strict:
        if tests["K"].holds is not True or tests["D"].holds is not True:
            return False
        lam, b = _dff_eigs(np.asarray(model.Dff))
        return lam > b
    if tests["K"].holds is not True or tests["D"].holds is not True:
        return False
    lam, b = _dff_eigs(np.asarray(model.Dff))
    return lam >= -b - slack * max(1.0, float(np.abs(model.Dff).max(initial=0.0)))


def _structure_certificate(model: Any, verdict: Verdict, strict: bool, method: str, evidence: dict[str, Any],
                           tests: Mapping[str, DefinitenessTest], tols: Mapping[str, float], t0: float,
                           storage: EnergyStorage | None = None, margins: Mapping[str, float] | None = None,
                           solver: Mapping[str, Any] | None = None) -> StructureCertificate:
    view = _SystemView(model.n_states, model.n_inputs, model.n_inputs)
    ev = {"route": "energy", "model": model.name, "n_dof": model.n_dof, **evidence}
    ev["tests"] = {k: v.to_dict() for k, v in tests.items()}
    return StructureCertificate(verdict=verdict, strict=strict, method=method, system=view, P=None,  # type: ignore
                                margins=dict(margins or {}), evidence=ev,
                                solver=dict(solver or {"name": "sparse-ldl", "status": "checked"}),
                                tolerances=dict(tols), seconds=time.perf_counter() - t0, model=model,
                                storage=storage, tests=dict(tests))


def certify_second_order(model: Any, strict: bool, method: str = "auto", *, tolerances: Mapping[str, Any] | None = None,
                         dense_max_states: int = DENSE_MAX_STATES, n_modes: int = 20, Kp: Any = None,
                         **dense_kwargs: Any) -> Certificate:
    """Certify or refute PR (``strict=False``) or SPR of a second-order model (see the module docstring).

    Called by :func:`lmispr.certify_pr` and :func:`lmispr.certify_spr` when
    they are given a :class:`~lmispr.plants.second_order.SecondOrderModel`.

    Parameters
    ----------
    model : SecondOrderModel
    strict : bool
    method : str
        ``"auto"`` (the energy certificate, else the dense route or the
        frequency witness); ``"dense"`` forces the first-order route.
    tolerances : dict
        ``pr_rtol`` (the semidefinite slack, default 1e-7), ``tol`` and the
        other keywords of :func:`lmispr.certify_spr`.
    dense_max_states : int
        The largest ``2N`` sent to the dense certifier (default 400).
    n_modes : int
        Modes computed by the shift-invert eigensolver for a frequency
        witness or an undamped-mode search (default 20).
    Kp : array_like, optional
        A position loop ``u = -Kp B' q + u'`` (collocated models only): the
        stiffness is ``K_eff = K + B Kp B'``, formed exactly by the
        extended-precision test (the double test bounds its rounding); the
        dense and witness routes use the rounded ``K_eff``.

    Returns
    -------
    Certificate
        A :class:`StructureCertificate`, or the dense certifier's
        Certificate (``evidence["route"] = "dense"``).

    Examples
    --------
    >>> from lmispr.plants import fe_beam
    >>> c = certify_second_order(fe_beam(100), strict=False)
    >>> c.verdict.value, c.storage.describe()["form"], c.verify()
    ('certified', 'blkdiag(K, M)', True)
    >>> c = certify_second_order(fe_beam(100), strict=True)                 # Dff = 0: G(0) = 0
    >>> c.verdict.value, c.reason, c.verify()
    ('refuted', 'hermitian_part_singular_at_dc', True)
    """
    from ..certificate import _merge_tolerances

    t0 = time.perf_counter()
    tols = _merge_tolerances(dict(tolerances or {}))
    slack = float(tols["pr_rtol"])
    if method not in ("auto", "dense", "hamiltonian", "lmi", "sweep"):
        raise ValueError(f"method must be auto or dense for a second-order model, found {method!r}")
    if method == "dense" or (method != "auto" and model.n_states <= dense_max_states):
        return _dense(model, strict, method if method != "dense" else "auto", t0, dense_kwargs, tols)
    if Kp is not None:
        if not model.collocated:
            raise ValueError("Kp (a position loop on the collocated output) needs a collocated model")
        Kp = np.atleast_2d(np.asarray(Kp, dtype=float))
        if Kp.shape != (model.n_inputs, model.n_inputs):
            raise ValueError(f"Kp must be {model.n_inputs} x {model.n_inputs}, found shape {Kp.shape}")
    lam_dff, b_dff = _dff_eigs(np.asarray(model.Dff))
    tests: dict[str, DefinitenessTest] = {}
    if model.collocated:
        tests = energy_tests(model, strict, slack, Kp=Kp)
        tM, tK, tD = tests["M"], tests["K"], tests["D"]
        if tM.holds is False:
            raise ValueError(f"M must be positive definite: {tM.reason}")
        common = {"collocated": True, "Dff_sym_min_eig": lam_dff, "Dff_sym_bound": b_dff}
        if strict:
            dff_scale = max(1.0, float(np.abs(model.Dff).max(initial=0.0)))
            if not lam_dff > b_dff + float(tols["tol"]) * dff_scale:
                # G(0) = Dff exactly (K > 0 or not: the static rate is zero), so G(0) + G(0)^H = Dff + Dff'
                return _structure_certificate(model, Verdict.REFUTED, True, method, {
                    **common, "reason": "hermitian_part_singular_at_dc", "omega": 0.0, "lambda_min": lam_dff,
                    "lambda_min_error_bound": b_dff,
                    "explanation": "the collocated rate output has G(0) = Dff (zero static velocity), and "
                                   "Dff + Dff' is not positive definite"}, tests, tols, t0)
            if tM.holds and tK.holds is True and tD.holds is True:
                st = EnergyStorage(_k_eff(model, Kp), model.sparse("M"), Kp=Kp, definite=True)
                return _structure_certificate(model, Verdict.CERTIFIED, True, method, {
                    **common, "reason": "energy_storage_strict",
                    "argument": "M, K, D_s > 0 (proved): A Hurwitz; PR by the energy storage; "
                                "G + G^H >= Dff + Dff' > 0"},
                    tests, tols, t0, storage=st,
                    margins={"M_margin": tM.margin, "K_margin": tK.margin, "D_margin": tD.margin,
                             "Dff_sym_min_eig": lam_dff})
            # K or D not proved definite: look for a mode on the imaginary axis (rigid or undamped)
            from .witness import undamped_mode

            if Kp is not None:
                model = _wrapped(model, Kp)
            ev = undamped_mode(model, n_modes=n_modes)
            if ev is not None:
                return _structure_certificate(model, Verdict.REFUTED, True, method, {**common, **ev}, tests, tols,
                                              t0)
            if model.n_states <= dense_max_states:
                return _dense(model, strict, "auto", t0, dense_kwargs, tols)
            over = any(t.reason.startswith("not attempted") for t in tests.values())
            return _structure_certificate(model, Verdict.INCONCLUSIVE, True, method, {
                **common, "reason": "factorization_over_memory_budget" if over else "definiteness_undecided",
                "explanation": f"SPR needs K > 0 and D_s > 0 (A Hurwitz); K: {tK.reason}; D: {tD.reason}; no "
                               f"undamped or rigid mode among the lowest {n_modes} modes"}, tests, tols, t0)
        # PR
        dff_ok = lam_dff >= -b_dff - slack * max(1.0, float(np.abs(model.Dff).max(initial=0.0)))
        if tK.holds is True and tD.holds is True and tM.holds is True and dff_ok:
            st = EnergyStorage(_k_eff(model, Kp), model.sparse("M"), Kp=Kp,
                               definite=True if tK.kind == "positive_definite" else None)
            return _structure_certificate(model, Verdict.CERTIFIED, False, method, {
                **common, "reason": "energy_storage",
                "K_proved": tK.kind, "D_proved": tD.kind,
                "argument": "dV/dt = y'u - q'' D_s q' - u' Dff_s u with V = (q'Kq + q''Mq')/2 >= 0"},
                tests, tols, t0, storage=st,
                margins={"M_margin": tM.margin, "K_margin": tK.margin, "D_margin": tD.margin,
                         "Dff_sym_min_eig": lam_dff})
        if tK.holds is False:
            return _structure_certificate(model, Verdict.REFUTED, False, method, {
                **common, "reason": "stiffness_indefinite", "witness_value": tK.witness_value,
                "witness_bound": tK.witness_bound, "witness": tK.witness,
                "explanation": "z'Kz < 0 with M > 0: M s^2 + D s + K is singular for some real s > 0 "
                               "(an unstable real mode)"}, tests, tols, t0)
        if not dff_ok and lam_dff < -b_dff:
            return _structure_certificate(model, Verdict.REFUTED, False, method, {
                **common, "reason": "hermitian_part_not_positive_semidefinite", "omega": 0.0,
                "lambda_min": lam_dff, "lambda_min_error_bound": b_dff}, tests, tols, t0)
        # fall through: D indefinite or undecided
    if Kp is not None:                                  # the other routes see the rounded K + B Kp B'
        model = _wrapped(model, Kp)
    if model.n_states <= dense_max_states:
        return _dense(model, strict, "auto", t0, dense_kwargs, tols)
    from .witness import frequency_witness

    ev = frequency_witness(model, strict, tols, n_modes=n_modes)
    verdict = Verdict.REFUTED if ev.get("refuted") else Verdict.INCONCLUSIVE
    if verdict is Verdict.INCONCLUSIVE:
        ev["reason"] = ev.get("reason") or "no_frequency_witness"
        ev["explanation"] = (f"{'non-collocated' if not model.collocated else 'energy conditions not met'}, "
                             f"2N = {model.n_states} > dense_max_states = {dense_max_states}: no certificate route; "
                             f"no frequency witness at the sampled frequencies")
        refused = [f"{k}: {t.reason}" for k, t in (tests or {}).items() if t.reason.startswith("not attempted")]
        if refused or "memory" in ev:           # a factorization over the memory budget: say so first
            ev["reason"] = "factorization_over_memory_budget"
            ev["explanation"] = "; ".join(refused + ([ev["memory"]] if "memory" in ev else []))
    return _structure_certificate(model, verdict, strict, method, {"collocated": model.collocated, **ev}, {}, tols,
                                  t0, solver={"name": "sparse-lu", "status": "witness"})


def _wrapped(model: Any, Kp: np.ndarray) -> Any:
    """The model with the rounded stiffness ``fl(K + B Kp B')`` (for the dense and witness routes)."""
    from ...plants.second_order import SecondOrderModel

    return SecondOrderModel(model.M, model.D, _k_eff(model, Kp), model.B, Dff=model.Dff, name=f"{model.name}+Kp",
                            metadata=dict(model.metadata), sym_rtol=model.sym_rtol)


def _dense(model: Any, strict: bool, method: str, t0: float, kwargs: Mapping[str, Any], tols: Mapping[str, float]
           ) -> Certificate:
    # the dense certifier is handed down by lmispr.certify.api (this layer does not import the one above it)
    dense_certify = kwargs.get("dense_certify")
    if dense_certify is None:
        raise ValueError(f"{model.name or 'the model'}: the dense first-order route needs dense_certify "
                         "(call lmispr.certify_pr or lmispr.certify_spr, which pass it)")
    A, B, C, D = model.to_first_order()
    c = dense_certify((A, B, C, D), strict, method, kwargs.get("solver"), kwargs.get("solver_options"),
                      kwargs.get("time_limit", 600.0), kwargs.get("lmi_max_states", 200), dict(tols))
    ev = {**c.evidence, "route": "dense", "n_dof": model.n_dof, "model": model.name}
    return replace(c, evidence=ev, seconds=time.perf_counter() - t0)
