"""Memory estimates of the sparse factorizations (issue 23): exact fill, mesh orderings, refusal before allocating."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.linalg import splu
from scipy.spatial import Delaunay

import lmispr
import lmispr.sparse_factor as sf
from lmispr.certify.structure.definiteness import ORDERINGS, check_definite, check_semidefinite
from lmispr.plants import SecondOrderModel, fe_beam, fe_plate, fe_truss
from lmispr.sparse_factor import FactorMemoryError, budgeted_splu, cholesky_counts, fill_ordering, plan_factor

ROOT = Path(__file__).resolve().parents[1]


def _mesh_matrix(seed: int, n_points: int = 400, dim: int = 2) -> sp.csc_matrix:
    """A random Delaunay mesh's graph with random SPD values (a weighted Laplacian plus a diagonal)."""
    rng = np.random.default_rng(seed)
    tri = Delaunay(rng.random((n_points, dim)))
    edges = set()
    for s in tri.simplices:
        for i in range(len(s)):
            for j in range(i + 1, len(s)):
                edges.add((min(s[i], s[j]), max(s[i], s[j])))
    e = np.array(sorted(edges))
    w = rng.uniform(0.5, 2.0, len(e))
    W = sp.coo_matrix((w, (e[:, 0], e[:, 1])), shape=(n_points, n_points))
    W = W + W.T
    return (sp.diags(np.asarray(W.sum(axis=1)).ravel() + rng.uniform(0.1, 1.0, n_points)) - W).tocsc()


def _superlu_l_nnz(A: sp.csc_matrix, perm: np.ndarray) -> tuple[int, int, bool]:
    lu = splu(A[perm][:, perm].tocsc(), permc_spec="NATURAL", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    return int(lu.L.nnz), int(lu.U.nnz), bool(np.array_equal(lu.perm_r, lu.perm_c))


@pytest.mark.parametrize("seed,dim", [(0, 2), (1, 2), (2, 3)])
@pytest.mark.parametrize("method", ["nd", "nd2", "levelset", "rcm", "natural"])
def test_fill_count_equals_superlu_on_random_meshes(seed, dim, method):
    A = _mesh_matrix(seed, 400 if dim == 2 else 250, dim)
    plan = plan_factor(A, "A", ordering=method)
    nl, nu, diag = _superlu_l_nnz(A, plan.perm)
    assert diag
    assert nl == plan.nnz_l and nu == plan.nnz_l                    # L + U = 2 nnz(L) (each with its diagonal)
    # the count also holds for the ordering before its postorder (the postorder does not change the fill)
    perm, _ = fill_ordering(A, method)
    assert int(cholesky_counts(A, perm)[0].sum()) == _superlu_l_nnz(A, perm)[0]


def test_fill_count_against_a_dense_symbolic_elimination():
    # an independent count: eliminate the dense boolean pattern column by column
    A = _mesh_matrix(5, 120, 2)
    perm, _ = fill_ordering(A, "levelset")
    P = (A[perm][:, perm].toarray() != 0)
    n = P.shape[0]
    for k in range(n):
        below = np.flatnonzero(P[k + 1:, k]) + k + 1
        P[np.ix_(below, below)] = True
    assert int(np.tril(P).sum()) == int(cholesky_counts(A, perm)[0].sum())


@pytest.mark.parametrize("make", [lambda: fe_plate(6), lambda: fe_truss(20), lambda: fe_beam(200)],
                         ids=["plate", "truss", "beam"])
def test_fill_count_on_fe_models(make):
    m = make()
    K = m.sparse("K").tocsc()
    rng = np.random.default_rng(3)
    G = K.copy()
    G.data = rng.uniform(-1.0, 1.0, G.nnz)                          # generic values on K's pattern
    G = (abs(G + G.T) + sp.diags(np.full(K.shape[0], 100.0))).tocsc()
    plans = [plan_factor(K, "K", ordering=method) for method in ORDERINGS]
    assert not np.array_equal(plans[0].perm, plans[1].perm)        # certify and verify() factor differently
    for plan in plans:
        assert _superlu_l_nnz(G, plan.perm)[0] == plan.nnz_l
        nl, _, diag = _superlu_l_nnz(K, plan.perm)                  # K's own values: exact cancellations only
        assert diag and nl <= plan.nnz_l and nl >= 0.97 * plan.nnz_l


def test_nested_dissection_beats_band_and_minimum_degree_on_a_grid():
    lap = sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], (60, 60))
    A = (sp.kronsum(lap, lap) + 0.01 * sp.identity(3600)).tocsc()
    nd = plan_factor(A, ordering="nd")
    ls = plan_factor(A, ordering="levelset")
    rcm = plan_factor(A, ordering="rcm")
    assert nd.ordering.startswith("nd") and nd.nnz_l < 0.7 * rcm.nnz_l and ls.nnz_l < 0.9 * rcm.nnz_l
    mmd = splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True}).L.nnz
    assert nd.nnz_l < 1.2 * mmd


def test_levelset_fallback_without_metis(monkeypatch):
    monkeypatch.setattr(sf, "metis_available", lambda: False)
    A = _mesh_matrix(7, 300, 2)
    perm, name = fill_ordering(A, "nd")
    assert name == "nd/levelset" and sorted(perm.tolist()) == list(range(300))
    p2, name2 = fill_ordering(A, "nd2")
    assert name2 == "nd2/levelset" and not np.array_equal(perm, p2)  # the verify() ordering is another one
    with pytest.raises(ValueError, match="method must be one of"):
        fill_ordering(A, "amd")


def test_budgeted_splu_solves_and_refuses_with_the_figures():
    A = _mesh_matrix(8, 300, 2)
    b = np.random.default_rng(8).standard_normal(300)
    f = budgeted_splu(A, "A", diag_pivot_thresh=0.0)
    np.testing.assert_allclose(A @ f.solve(b), b, rtol=0, atol=1e-10)
    np.testing.assert_allclose(A.T @ f.solve(b, trans="T"), b, rtol=0, atol=1e-10)
    Z = (A + 1j * sp.identity(300)).tocsc()
    fz = budgeted_splu(Z, "Z")
    np.testing.assert_allclose(Z @ fz.solve(b.astype(complex)), b, rtol=0, atol=1e-10)
    plan = plan_factor(A, "A", budget=1000.0)
    assert not plan.fits
    with pytest.raises(FactorMemoryError, match=r"factorization of A would need about .* GiB .* budget of .* GiB"):
        budgeted_splu(A, "A", budget=1000.0)


def _tiny_budget(monkeypatch, value: float = 1e4) -> None:
    monkeypatch.setattr(sf, "memory_budget", lambda *a, **k: value)


def test_tiny_budget_makes_the_definiteness_tests_undecided(monkeypatch):
    A = _mesh_matrix(9, 300, 2)
    assert check_definite(A, "A").holds is True
    t = check_definite(A, "A", memory_budget=1e4)
    assert t.holds is None and t.factor_nnz == 0
    assert "not attempted" in t.reason and "GiB" in t.reason and "budget" in t.reason
    s = check_semidefinite(A, "A", 1e-9, memory_budget=1e4)
    assert s.holds is None and "not attempted" in s.reason
    _tiny_budget(monkeypatch)
    assert check_definite(A, "A").holds is None                     # the default budget is the one used


def test_tiny_budget_gives_an_inconclusive_certificate_with_the_reason(monkeypatch):
    m = fe_plate(9)                                               # 1080 states: the sparse route, not the dense one
    assert lmispr.certify_pr(m).verdict is lmispr.Verdict.CERTIFIED
    _tiny_budget(monkeypatch)
    cert = lmispr.certify_pr(m)
    assert cert.verdict is lmispr.Verdict.INCONCLUSIVE
    assert cert.reason == "factorization_over_memory_budget"
    assert "GiB" in cert.evidence["explanation"] and "budget" in cert.evidence["explanation"]
    # SPR is still refuted at G(0) = Dff = 0, which needs no factorization
    assert lmispr.certify_spr(m).reason == "hermitian_part_singular_at_dc"


def test_design_paths_raise_a_memory_error_naming_the_matrix(monkeypatch):
    from lmispr.plants import modal_model

    m = fe_plate(9)
    _tiny_budget(monkeypatch)
    with pytest.raises(FactorMemoryError, match=r"K - w\^2 M \+ j w D at w = 2 would need about"):
        m.freqresp(2.0)
    with pytest.raises(MemoryError, match="GiB"):
        modal_model(m, 4)


def test_the_certificate_with_mesh_orderings_stays_sound():
    m = fe_plate(6)
    c = lmispr.certify_pr(m)
    assert c.verdict is lmispr.Verdict.CERTIFIED and c.verify() is True
    assert {t["ordering"] for t in c.evidence["tests"].values()} == {ORDERINGS[0]}
    # indefinite: the witness maps back through the ordering; z'Kz < 0 checked independently (dense)
    K = m.sparse("K").tocsc()
    lam1 = float(np.linalg.eigvalsh(K.toarray())[0])
    Kbad = (K - 2.0 * lam1 * sp.identity(K.shape[0])).tocsc()
    for o in ORDERINGS:
        t = check_definite(Kbad, "K", ordering=o)
        assert t.holds is False
        z = t.witness
        assert float(z @ (Kbad.toarray() @ z)) < 0
    bad = SecondOrderModel(m.M, m.D, Kbad, m.B)
    cb = lmispr.certify_pr(bad)
    assert cb.verdict is lmispr.Verdict.REFUTED and cb.verify() is True
    # tampered: a certificate of the good model does not verify on a different stiffness
    d = c.to_dict()
    with pytest.raises(ValueError):
        type(c).from_dict(d, model=bad)


_CHILD = textwrap.dedent("""
    import json, resource, sys
    import lmispr
    from lmispr.plants import fe_plate
    from lmispr.sparse_factor import plan_factor
    m = fe_plate({n})
    plan = plan_factor(m.sparse("K"), "K")
    with open("/proc/self/status") as fh:
        vm = [float(l.split()[1]) * 1024 for l in fh if l.startswith("VmSize:")][0]
    cap = vm + {extra}
    resource.setrlimit(resource.RLIMIT_AS, (int(cap), int(cap)))
    c = lmispr.certify_pr(m)
    print(json.dumps({{"verdict": c.verdict.value, "reason": c.reason, "nnz_l": plan.nnz_l,
                      "explanation": c.evidence.get("explanation", "")}}))
""")


def test_address_space_cap_gives_inconclusive_not_a_crash():
    # the factor of K needs ~ 280 B x nnz(L) > 150 MB; the child may allocate only 100 MB more than it holds
    code = _CHILD.format(n=50, extra=100 * 2 ** 20)
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600, check=False)
    assert p.returncode == 0, p.stderr[-2000:]
    out = json.loads(p.stdout.strip().splitlines()[-1])
    assert out["nnz_l"] * 280 > 150 * 2 ** 20
    assert out["verdict"] == "inconclusive" and out["reason"] == "factorization_over_memory_budget"
    assert "GiB" in out["explanation"]


def test_budget_from_the_environment(monkeypatch):
    m = fe_plate(9)
    monkeypatch.setenv(sf.BUDGET_ENV, "0.00001")                     # 10 kB
    assert sf.factor_budget() == pytest.approx(1e-5 * 2 ** 30)
    cert = lmispr.certify_pr(m)
    assert cert.verdict is lmispr.Verdict.INCONCLUSIVE and cert.reason == "factorization_over_memory_budget"
    assert sf.BUDGET_ENV in cert.evidence["explanation"]
    monkeypatch.setenv(sf.BUDGET_ENV, "lots")
    with pytest.raises(ValueError, match="LMISPR_FACTOR_MEMORY_GB must be a nonnegative number"):
        sf.factor_budget()
    monkeypatch.setenv(sf.BUDGET_ENV, "8")
    assert lmispr.certify_pr(m).verdict is lmispr.Verdict.CERTIFIED
