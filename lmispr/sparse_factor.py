"""Sparse factorizations that estimate their memory first: a mesh ordering, the exact fill, a budget.

SuperLU (``scipy.sparse.linalg.splu``) chooses its column ordering and
grows its storage while it factorizes, so a factorization whose fill does
not fit is discovered only when an allocation fails (or the kernel's OOM
killer ends the process). Here the order is the other way round:

1. **Ordering.** :func:`fill_ordering` returns a symmetric fill-reducing
   permutation of the pattern of ``A + A'``: nested dissection, by METIS
   (the optional ``pymetis`` package, extra ``[mesh]``) or by the level-set
   dissection of :func:`levelset_dissection` (written here; separators are
   the middle breadth-first level of a pseudo-peripheral search). On 2-D
   and 3-D meshes nested dissection gives ``O(n log n)`` and ``O(n^4/3)``
   fill, against the much larger fill of minimum degree on large grids.
2. **Exact fill.** :func:`cholesky_counts` returns the column counts of the
   Cholesky factor ``L`` of the permuted pattern (the elimination tree, its
   postorder and the row-subtree skeleton with vectorised lowest common
   ancestors), with no numeric work. The Python loop is the elimination
   tree's, ``O(nnz(A))``.
3. **Estimate and budget.** :func:`plan_factor` turns the count into bytes
   (measured coefficients, :data:`SPLU_BYTES_PER_FILL`) and compares them
   with a budget (:func:`factor_budget`: the environment variable
   ``LMISPR_FACTOR_MEMORY_GB``, else :func:`lmispr.memory.memory_budget`, a
   quarter of the physical memory). :func:`budgeted_splu` factorizes the
   pre-permuted matrix with ``permc_spec="NATURAL"`` only when the estimate
   fits, and raises :class:`FactorMemoryError` (a ``MemoryError``) naming
   the matrix, the estimate and the budget otherwise.

With ``SymmetricMode`` and no pivoting SuperLU's factor has exactly the
counted structure (``nnz(L + U) = 2 nnz(L) - n``, tested); with partial
pivoting (complex shifted matrices) the pivoting may add fill, so
:func:`budgeted_splu` keeps a margin (:data:`PIVOT_FILL_MARGIN`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, dijkstra, reverse_cuthill_mckee

from .memory import memory_budget

__all__ = [
    "FactorMemoryError",
    "FactorPlan",
    "BUDGET_ENV",
    "factor_budget",
    "PermutedLU",
    "ORDERING_METHODS",
    "SPLU_BYTES_PER_FILL",
    "PIVOT_FILL_MARGIN",
    "DEFAULT_PIVOT_THRESH",
    "metis_available",
    "levelset_dissection",
    "fill_ordering",
    "cholesky_counts",
    "plan_factor",
    "budgeted_splu",
    "shift_invert_operator",
    "pencil_plan",
]

#: ``"nd"``: METIS nested dissection when ``pymetis`` is installed, else the level-set dissection (seed 0)
#: (in :func:`plan_factor`: or reverse Cuthill-McKee when its counted fill is smaller, as on slender beams);
#: ``"nd2"``: METIS on the vertices relabelled by a seeded permutation, else the level-set dissection with seed 1: a second ordering,
#: different from ``"nd"`` (in :func:`plan_factor`: or Cuthill-McKee, the reverse of RCM, on slender structures);
#: ``"levelset"``: the level-set dissection with seed 1, with or without METIS;
#: ``"rcm"``: reverse Cuthill-McKee (a band ordering); ``"natural"``: the given order.
ORDERING_METHODS = ("nd", "nd2", "levelset", "rcm", "natural")

#: Peak bytes per stored entry of ``L`` (``nnz(L)``, diagonal included) of one SuperLU factorization and its
#: solves, real and complex. Measured in a subprocess (``VmHWM`` beyond the input, ``benchmarks/fe_memory.py``):
#: see the docs page ``fe-scale``; the values used include a margin over the largest measured ratio.
SPLU_BYTES_PER_FILL = {"real": 40.0, "complex": 96.0}

#: Extra fill allowed for a factorization with partial pivoting (``diag_pivot_thresh > 0``).
PIVOT_FILL_MARGIN = 1.5

#: The default threshold of :func:`budgeted_splu`: a diagonal pivot is kept when it is at least this fraction
#: of its column's largest entry. On ``K - w^2 M + j w D`` of ``fe_plate(40)`` (w = 0.1, 2, 30) 0.1 kept every
#: diagonal pivot (the counted fill, residual 1e-11 to 3e-15), while SuperLU's default 1.0 pivoted off the
#: diagonal and nearly doubled the fill (nnz(L) 0.68 M -> 1.2 M).
DEFAULT_PIVOT_THRESH = 0.1

#: Leaves of the level-set dissection: subgraphs of at most this many vertices are ordered by RCM.
_LEAF = 200


#: The environment variable that sets the budget of the sparse factorizations, in GiB.
BUDGET_ENV = "LMISPR_FACTOR_MEMORY_GB"


def factor_budget() -> float:
    """The default budget of a sparse factorization, in bytes.

    ``LMISPR_FACTOR_MEMORY_GB`` (GiB) when it is set, else
    :func:`lmispr.memory.memory_budget` (a quarter of the physical memory,
    at most half of the address-space headroom). A value that is not a
    nonnegative number raises ValueError naming the variable.

    Examples
    --------
    >>> import os
    >>> os.environ.get(BUDGET_ENV) is not None or factor_budget() == memory_budget()
    True
    """
    import os

    raw = os.environ.get(BUDGET_ENV)
    if raw is None or raw.strip() == "":
        return memory_budget()
    try:
        gib = float(raw)
    except ValueError:
        gib = float("nan")
    if not gib >= 0 or not math.isfinite(gib):
        raise ValueError(f"{BUDGET_ENV} must be a nonnegative number of GiB, found {raw!r}")
    return gib * 2 ** 30


class FactorMemoryError(MemoryError):
    """A sparse factorization refused before it started: its estimated memory exceeds the budget.

    Attributes
    ----------
    name : str
        The matrix.
    estimate, budget : float
        Bytes.
    """

    def __init__(self, name: str, estimate: float, budget: float, detail: str = ""):
        self.name, self.estimate, self.budget = name, float(estimate), float(budget)
        super().__init__(
            f"the sparse factorization of {name} would need about {estimate / 2 ** 30:.3g} GiB ({detail}), over the "
            f"memory budget of {budget / 2 ** 30:.3g} GiB: on a machine with more memory, raise the budget "
            f"(environment variable {BUDGET_ENV}=<GiB>, or memory_budget=/budget= where the function takes it), "
            f"or reduce the model")


@dataclass(frozen=True)
class FactorPlan:
    """The symbolic analysis of a sparse symmetric pattern: ordering, exact Cholesky fill, memory estimate.

    Attributes
    ----------
    perm : numpy.ndarray
        The ordering: the factorized matrix is ``A[perm][:, perm]`` (postordered along its elimination tree).
    ordering : str
        The method (``"nd/metis"``, ``"nd/levelset"``, ``"levelset"``, ``"rcm"``, ``"natural"``).
    n, nnz_a : int
        Order and stored entries of the pattern of ``A + A'`` (diagonal included).
    nnz_l : int
        Stored entries of the Cholesky factor ``L`` of the permuted pattern, diagonal included (exact).
    bytes : float
        The memory estimate of the factorization.
    budget : float
        The budget it was compared with.
    seconds : float
        Time of the ordering and the count.
    """

    perm: np.ndarray
    ordering: str
    n: int
    nnz_a: int
    nnz_l: int
    bytes: float
    budget: float
    seconds: float

    @property
    def fits(self) -> bool:
        """Whether the estimate is within the budget."""
        return bool(self.bytes <= self.budget)

    def describe(self) -> str:
        """One line: the fill, the estimate and the budget."""
        return (f"{self.ordering} ordering, nnz(L) = {self.nnz_l:,} (fill x{self.nnz_l / max(self.nnz_a, 1):.1f}), "
                f"estimate {self.bytes / 2 ** 30:.3g} GiB, budget {self.budget / 2 ** 30:.3g} GiB")


def _pattern(A: Any) -> sp.csr_matrix:
    """The symmetric pattern of ``A + A'`` without the diagonal, sorted CSR of int8 ones."""
    A = sp.csr_matrix(A)
    n = A.shape[0]
    if A.shape != (n, n):
        raise ValueError(f"A must be square, found shape {A.shape}")
    P = sp.csr_matrix((np.ones(A.nnz, dtype=np.int8), A.indices, A.indptr), shape=A.shape)
    S = (P + P.T).tocoo()
    keep = S.row != S.col
    G = sp.csr_matrix((np.ones(int(keep.sum()), dtype=np.int8), (S.row[keep], S.col[keep])), shape=A.shape)
    G.sort_indices()
    return G


def metis_available() -> bool:
    """Whether ``pymetis`` (METIS nested dissection) is installed.

    Examples
    --------
    >>> isinstance(metis_available(), bool)
    True
    """
    try:
        import pymetis  # noqa: F401
    except ImportError:
        return False
    return True


def _metis_order(G: sp.csr_matrix, seed: int = 0) -> np.ndarray:
    """METIS nested dissection; ``seed != 0`` relabels the vertices first (a seeded permutation), which gives
    METIS another ordering (its ``seed`` option alone did not change it here)."""
    import pymetis

    if seed:
        q = np.random.default_rng(seed).permutation(G.shape[0])
        Gq = G[q][:, q].tocsr()
        Gq.sort_indices()
        return q[_metis_order(Gq, 0)]
    opts = pymetis.Options()
    opts.seed = 0
    adj = np.asarray(G.indptr, dtype=np.int64), np.asarray(G.indices, dtype=np.int64)
    if hasattr(pymetis, "CSRAdjacency"):
        perm, _ = pymetis.nested_dissection(pymetis.CSRAdjacency(*adj), options=opts)
    else:                                                             # pymetis < 2025.2
        perm, _ = pymetis.nested_dissection(xadj=adj[0], adjncy=adj[1], options=opts)
    # METIS_NodeND: row i of the permuted matrix is row perm[i] of A (checked by a test through the fill count)
    return np.asarray(perm, dtype=np.int64)


def _levels(G: sp.csr_matrix, start: int) -> np.ndarray:
    """Breadth-first levels from ``start`` (unweighted shortest paths, in C)."""
    d = dijkstra(G, directed=False, indices=start, unweighted=True)
    return np.where(np.isfinite(d), d, -1).astype(np.int64)


def _split(G: sp.csr_matrix, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(part_a, part_b, separator)`` of a connected graph by a middle breadth-first level, or None."""
    n = G.shape[0]
    start = int(np.random.default_rng(seed).integers(n)) if seed else 0
    start = int(np.argmax(_levels(G, start)))           # one sweep: a pseudo-peripheral start
    lev = _levels(G, start)
    depth = int(lev.max())
    if depth < 2:
        return None
    counts = np.bincount(lev, minlength=depth + 1)
    cum = np.cumsum(counts)
    mid = int(np.clip(np.searchsorted(cum, n / 2), 1, depth - 1))
    sep = lev == mid
    # thin the separator: a separator vertex with no neighbour beyond it joins the near side
    beyond = np.asarray(G[np.flatnonzero(sep)][:, np.flatnonzero(lev > mid)].sum(axis=1)).ravel() > 0
    sep_idx = np.flatnonzero(sep)
    near = lev < mid
    near[sep_idx[~beyond]] = True
    sep[sep_idx[~beyond]] = False
    return np.flatnonzero(near), np.flatnonzero(lev > mid), np.flatnonzero(sep)


def _dissect(G: sp.csr_matrix, seed: int) -> np.ndarray:
    """The level-set nested dissection order of ``G`` (local indices)."""
    out: list[np.ndarray] = []
    # an explicit stack of (vertices, is_separator): a separator is emitted after both of its parts
    stack: list[tuple[np.ndarray, bool]] = [(np.arange(G.shape[0]), False)]
    while stack:
        nodes, done = stack.pop()
        if done or nodes.size <= _LEAF:
            if not done and nodes.size > 2:
                sub = G[nodes][:, nodes]
                nodes = nodes[reverse_cuthill_mckee(sub.tocsr(), symmetric_mode=True)]
            out.append(nodes)
            continue
        sub = G[nodes][:, nodes].tocsr()
        ncomp, lab = connected_components(sub, directed=False)
        if ncomp > 1:
            for c in range(ncomp - 1, -1, -1):
                stack.append((nodes[lab == c], False))
            continue
        parts = _split(sub, seed)
        if parts is None:
            stack.append((nodes[reverse_cuthill_mckee(sub, symmetric_mode=True)], True))
            continue
        a, b, s = parts
        stack.append((nodes[s], True))                       # popped last: the separator goes after a and b
        stack.append((nodes[b], False))
        stack.append((nodes[a], False))
    # the stack pops a, then b, then the separator; out is in elimination order
    return np.concatenate(out) if out else np.zeros(0, dtype=np.int64)


def levelset_dissection(A: Any, *, seed: int = 0) -> np.ndarray:
    """A nested dissection ordering of the pattern of ``A + A'`` by breadth-first level-set separators.

    Each connected subgraph larger than 200 vertices is split by the middle
    level of a breadth-first search from a pseudo-peripheral vertex (the
    start of the search is vertex 0 for ``seed=0``, a seeded random vertex
    otherwise), the parts are ordered first and the separator last; small
    subgraphs (up to 200 vertices) are ordered by reverse Cuthill-McKee.

    Examples
    --------
    >>> import scipy.sparse as sp
    >>> G = sp.kron(sp.eye(30), sp.diags([1, 1, 1], [-1, 0, 1], (30, 30))) + sp.diags([1, 1], [-30, 30], (900, 900))
    >>> p = levelset_dissection(G)
    >>> sorted(p.tolist()) == list(range(900))
    True
    """
    return _dissect(_pattern(A), int(seed)).astype(np.int64)


def fill_ordering(A: Any, method: str = "nd") -> tuple[np.ndarray, str]:
    """``(perm, name)``: a symmetric fill-reducing ordering of the pattern of ``A + A'`` (see ORDERING_METHODS).

    Examples
    --------
    >>> import scipy.sparse as sp
    >>> p, name = fill_ordering(sp.eye(4), "natural")
    >>> p.tolist(), name
    ([0, 1, 2, 3], 'natural')
    """
    n = sp.csr_matrix(A).shape[0]
    if method == "natural":
        return np.arange(n, dtype=np.int64), "natural"
    G = _pattern(A)
    if method == "rcm":
        return reverse_cuthill_mckee(G, symmetric_mode=True).astype(np.int64), "rcm"
    if method == "nd":
        if metis_available() and n > _LEAF:
            return _metis_order(G), "nd/metis"
        return _dissect(G, 0).astype(np.int64), "nd/levelset"
    if method == "nd2":
        if metis_available() and n > _LEAF:
            return _metis_order(G, seed=1), "nd2/metis"
        return _dissect(G, 1).astype(np.int64), "nd2/levelset"
    if method == "levelset":
        return _dissect(G, 1).astype(np.int64), "levelset"
    raise ValueError(f"method must be one of {ORDERING_METHODS}, found {method!r}")


def _etree(G: sp.csr_matrix) -> np.ndarray:
    """The elimination tree of a symmetric pattern (Liu's algorithm with path compression)."""
    n = G.shape[0]
    U = sp.triu(G, 1, format="csc")                      # column k: the rows i < k
    ptr = U.indptr.tolist()
    idx = U.indices.tolist()
    parent = [-1] * n
    anc = [-1] * n
    for k in range(n):
        for p in range(ptr[k], ptr[k + 1]):
            i = idx[p]
            while i != -1 and i < k:
                nxt = anc[i]
                anc[i] = k
                if nxt == -1:
                    parent[i] = k
                i = nxt
    return np.asarray(parent, dtype=np.int64)


def _postorder(parent: np.ndarray) -> np.ndarray:
    """A postorder of the forest ``parent`` (children in increasing order)."""
    n = parent.size
    kids = np.argsort(np.where(parent < 0, n, parent), kind="stable")
    counts = np.bincount(parent[parent >= 0], minlength=n)
    start = np.concatenate([[0], np.cumsum(counts)]).tolist()
    kids_l = kids.tolist()
    post: list[int] = []
    roots = np.flatnonzero(parent < 0).tolist()
    for r in roots:
        stack = [(r, 0)]
        while stack:
            v, c = stack.pop()
            if c < start[v + 1] - start[v]:
                stack.append((v, c + 1))
                stack.append((kids_l[start[v] + c], 0))
            else:
                post.append(v)
    return np.asarray(post, dtype=np.int64)


def cholesky_counts(A: Any, perm: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(counts, parent, post)``: the Cholesky column counts of the pattern of ``A[perm][:, perm]``, exactly.

    ``counts[j]`` is the number of stored entries of column ``j`` of ``L``
    (diagonal included) in the *postordered* numbering, ``parent`` the
    elimination tree in that numbering and ``post`` the postorder: the
    factorized matrix with this fill is ``A[perm[post]][:, perm[post]]``.
    No numeric factorization; the row-subtree skeleton: a row's subtree is
    the union of the tree paths from its leaves, so ``counts[j]`` is the
    subtree sum of ``+1`` at every leaf, ``-1`` at the lowest common
    ancestor of consecutive leaves and ``-1`` at the parent of every row.

    Examples
    --------
    >>> import scipy.sparse as sp
    >>> A = sp.csr_matrix(np.array([[4, 1, 1, 1], [1, 4, 0, 0], [1, 0, 4, 0], [1, 0, 0, 4.]]))   # arrow: full fill
    >>> int(cholesky_counts(A)[0].sum()), int(cholesky_counts(A, np.array([1, 2, 3, 0]))[0].sum())
    (10, 7)
    """
    G = _pattern(A)
    n = G.shape[0]
    if perm is not None:
        perm = np.asarray(perm, dtype=np.int64)
        G = G[perm][:, perm].tocsr()
    parent0 = _etree(G)
    post = _postorder(parent0)
    inv = np.empty(n, dtype=np.int64)
    inv[post] = np.arange(n)
    parent = np.where(parent0[post] >= 0, inv[np.maximum(parent0[post], 0)], -1)
    Gp = G[post][:, post]
    low = (sp.tril(Gp, 0, format="csr") + sp.identity(n, format="csr", dtype=np.int8)).tocsr()
    low.sort_indices()
    rows = np.repeat(np.arange(n), np.diff(low.indptr))
    cols = low.indices.astype(np.int64)
    first = np.arange(n)                                  # first descendant in postorder: children come first
    for j in range(n):
        p = parent[j]
        if p >= 0 and first[j] < first[p]:
            first[p] = first[j]
    prev = np.empty_like(cols)
    prev[1:] = cols[:-1]
    rowstart = np.zeros(cols.size, dtype=bool)
    rowstart[low.indptr[:-1][np.diff(low.indptr) > 0]] = True
    prev[rowstart] = -1
    leaf = prev < first[cols]
    lr, lc = rows[leaf], cols[leaf]
    w = np.zeros(n + 1, dtype=np.int64)
    np.add.at(w, lc, 1)
    has_prev = np.zeros(lr.size, dtype=bool)
    has_prev[1:] = lr[1:] == lr[:-1]
    a, b = lc[np.flatnonzero(has_prev) - 1], lc[has_prev]
    np.add.at(w, _lca(parent, a, b), -1)
    pr = parent[parent >= 0]
    np.add.at(w, pr, -1)
    cs = np.concatenate([[0], np.cumsum(w[:n])])
    counts = cs[np.arange(n) + 1] - cs[first]
    return counts, parent, post


def _lca(parent: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Lowest common ancestors of ``a < b`` in a postordered tree: the lowest ancestor of ``a`` that is ``>= b``."""
    n = parent.size
    up = [np.append(np.where(parent >= 0, parent, n), n)]   # n: a sentinel above every root
    for _ in range(max(1, math.ceil(math.log2(n + 1)))):
        up.append(up[-1][up[-1]])
    x = a.copy()
    for k in range(len(up) - 1, -1, -1):
        y = up[k][x]
        move = y < b
        x = np.where(move, y, x)
    return up[0][x]


def _best_ordering(A: Any, ordering: str) -> tuple[np.ndarray, str, np.ndarray, np.ndarray]:
    """``(perm, label, counts, post)``; for ``"nd"``/``"levelset"`` a band ordering first when it fills little.

    A slender (1-D) structure has a band ordering with ``nnz(L) <= 2 nnz(A)``:
    it is kept without the dissection (``"nd"``: reverse Cuthill-McKee;
    ``"levelset"``: its reverse, Cuthill-McKee, so that the two orderings
    differ; ``"nd2"`` too). Otherwise the dissection is computed and the smaller fill kept.
    """
    if ordering not in ("nd", "nd2", "levelset"):
        perm, label = fill_ordering(A, ordering)
        counts, _, post = cholesky_counts(A, perm)
        return perm, label, counts, post
    band, _ = fill_ordering(A, "rcm")
    band, blabel = (band, "rcm") if ordering == "nd" else (band[::-1].copy(), "cm")
    cb, _, pb = cholesky_counts(A, band)
    if cb.sum() <= 2 * sp.csr_matrix(A).nnz:
        return band, blabel, cb, pb
    perm, label = fill_ordering(A, ordering)
    counts, _, post = cholesky_counts(A, perm)
    if cb.sum() < counts.sum():
        return band, blabel, cb, pb
    return perm, label, counts, post


def plan_factor(A: Any, name: str = "A", *, ordering: str = "nd", budget: float | None = None,
                kind: str = "real", fill_margin: float = 1.0) -> FactorPlan:
    """The ordering, exact fill and memory estimate of a factorization of ``A`` (no numeric work).

    ``ordering="nd"`` keeps nested dissection or reverse Cuthill-McKee,
    whichever has the smaller exact fill (RCM wins on slender 1-D
    structures, and is kept without computing the dissection when
    ``nnz(L) <= 2 nnz(A)``); ``"nd2"`` and ``"levelset"`` likewise with Cuthill-McKee. ``kind`` is ``"real"`` or ``"complex"`` (the bytes per entry of
    :data:`SPLU_BYTES_PER_FILL`), ``fill_margin`` multiplies the fill (for
    pivoting), ``budget`` defaults to :func:`factor_budget`.

    Examples
    --------
    >>> import scipy.sparse as sp
    >>> T = sp.diags([[-1.0] * 99, [2.0] * 100, [-1.0] * 99], [-1, 0, 1])
    >>> plan = plan_factor(T, "T")
    >>> plan.nnz_l, plan.fits
    (199, True)
    """
    t0 = time.perf_counter()
    if kind not in SPLU_BYTES_PER_FILL:
        raise ValueError(f"kind must be one of {tuple(SPLU_BYTES_PER_FILL)}, found {kind!r}")
    perm, label, counts, post = _best_ordering(A, ordering)
    n = counts.size
    nnz_l = int(counts.sum())
    nnz_a = int(sp.csr_matrix(A).nnz)
    est = SPLU_BYTES_PER_FILL[kind] * fill_margin * nnz_l + 48.0 * nnz_a + 64.0 * n
    bud = factor_budget() if budget is None else float(budget)
    return FactorPlan(perm[post], label, n, nnz_a, nnz_l, float(est), bud, time.perf_counter() - t0)


class PermutedLU:
    """A SuperLU factorization of ``A[perm][:, perm]`` that solves with ``A`` (see :func:`budgeted_splu`).

    Attributes
    ----------
    lu : scipy.sparse.linalg.SuperLU
        The factorization of the permuted matrix.
    perm : numpy.ndarray
    plan : FactorPlan
    shape : tuple
    """

    def __init__(self, lu: Any, plan: FactorPlan, shape: tuple[int, int]):
        self.lu, self.plan, self.perm, self.shape = lu, plan, plan.perm, shape

    def solve(self, b: np.ndarray, trans: str = "N") -> np.ndarray:
        """``x`` with ``A x = b`` (``trans="T"``: ``A' x = b``, ``"H"``: ``A^H x = b``)."""
        b = np.asarray(b)
        y = self.lu.solve(np.ascontiguousarray(b[self.perm]), trans=trans)
        x = np.empty_like(y)
        x[self.perm] = y
        return x


def budgeted_splu(A: Any, name: str, *, ordering: str = "nd", budget: float | None = None,
                  diag_pivot_thresh: float | None = None, symmetric_mode: bool = True,
                  plan: FactorPlan | None = None) -> PermutedLU:
    """Factorize a matrix with a symmetric pattern after the estimate of :func:`plan_factor` says it fits.

    Raises :class:`FactorMemoryError` (before any numeric allocation) when
    the estimate exceeds the budget. ``diag_pivot_thresh=0`` (no pivoting)
    gives exactly the counted fill; otherwise (default
    :data:`DEFAULT_PIVOT_THRESH`, with ``SymmetricMode``) the estimate
    carries :data:`PIVOT_FILL_MARGIN`. An allocation failure inside SuperLU that
    the estimate missed is re-raised as :class:`FactorMemoryError` too.

    Examples
    --------
    >>> import scipy.sparse as sp
    >>> T = sp.diags([[-1.0] * 9, [2.0] * 10, [-1.0] * 9], [-1, 0, 1], format="csc")
    >>> f = budgeted_splu(T, "T")
    >>> bool(np.allclose(T @ f.solve(np.ones(10)), 1.0))
    True
    >>> try:
    ...     budgeted_splu(T, "T", budget=10.0)
    ... except FactorMemoryError as exc:
    ...     print(str(exc)[:42])
    the sparse factorization of T would need a
    """
    from scipy.sparse.linalg import splu

    A = sp.csc_matrix(A)
    kind = "complex" if np.iscomplexobj(A.data) else "real"
    if diag_pivot_thresh is None:
        diag_pivot_thresh = DEFAULT_PIVOT_THRESH
    pivots = diag_pivot_thresh > 0
    if plan is None:
        plan = plan_factor(A, name, ordering=ordering, budget=budget, kind=kind,
                           fill_margin=PIVOT_FILL_MARGIN if pivots else 1.0)
    if not plan.fits:
        raise FactorMemoryError(name, plan.bytes, plan.budget, plan.describe())
    p = plan.perm
    Ap = A[p][:, p].tocsc()
    opts = {"SymmetricMode": True} if symmetric_mode else {}
    try:
        lu = splu(Ap, permc_spec="NATURAL", diag_pivot_thresh=float(diag_pivot_thresh), options=opts)
    except MemoryError as exc:
        raise FactorMemoryError(name, plan.bytes, plan.budget, f"{plan.describe()}; SuperLU: {exc}") from exc
    return PermutedLU(lu, plan, A.shape)


def shift_invert_operator(K: Any, M: Any, sigma: float, name: str = "K - sigma M", *,
                          budget: float | None = None) -> Any:
    """``OPinv`` for ``eigsh(K, M=M, sigma=sigma, OPinv=...)``: ``(K - sigma M)^-1`` by :func:`budgeted_splu`.

    Raises :class:`FactorMemoryError` when the factorization does not fit
    (scipy's own shift-invert would try it with its own ordering).

    Examples
    --------
    >>> import scipy.sparse as sp
    >>> from scipy.sparse.linalg import eigsh
    >>> T = sp.diags([[-1.0] * 99, [2.0] * 100, [-1.0] * 99], [-1, 0, 1], format="csc")
    >>> op = shift_invert_operator(T, sp.identity(100), 0.0)
    >>> lam = eigsh(T, k=1, sigma=0.0, OPinv=op, return_eigenvectors=False)
    >>> bool(abs(lam[0] - (2 - 2 * np.cos(np.pi / 101))) < 1e-12)
    True
    """
    from scipy.sparse.linalg import LinearOperator

    K = sp.csc_matrix(K)
    X = (K - float(sigma) * sp.csc_matrix(M)).tocsc() if sigma != 0.0 else K
    # sigma <= 0 below a semidefinite K: X is definite and needs no pivoting (the exact counted fill)
    f = budgeted_splu(X, name, budget=budget, diag_pivot_thresh=0.0 if sigma <= 0.0 else 0.1)
    return LinearOperator(X.shape, matvec=lambda v: f.solve(np.asarray(v, dtype=float).ravel()), dtype=float)


def pencil_plan(*mats: Any, name: str = "K - w^2 M + j w D", kind: str = "complex", ordering: str = "nd",
                budget: float | None = None) -> FactorPlan:
    """The plan of every matrix whose pattern is within the union of the patterns of ``mats`` (a pencil).

    One ordering and fill count serves all the shifts ``K + s D + s^2 M``
    (with the pivoting margin :data:`PIVOT_FILL_MARGIN`): pass it as
    ``plan=`` to :func:`budgeted_splu`.

    Examples
    --------
    >>> import scipy.sparse as sp
    >>> K = sp.diags([[-1.0] * 9, [2.0] * 10, [-1.0] * 9], [-1, 0, 1], format="csc")
    >>> plan = pencil_plan(K, sp.identity(10))
    >>> f = budgeted_splu((K - 0.5j * sp.identity(10)).tocsc(), "Z", plan=plan)
    >>> bool(np.allclose((K - 0.5j * sp.identity(10)) @ f.solve(np.ones(10, dtype=complex)), 1.0))
    True
    """
    pattern = sp.csc_matrix(abs(sp.csc_matrix(mats[0])))
    for X in mats[1:]:
        pattern = pattern + abs(sp.csc_matrix(X))
    return plan_factor(pattern.tocsc(), name, ordering=ordering, budget=budget, kind=kind,
                       fill_margin=PIVOT_FILL_MARGIN)
