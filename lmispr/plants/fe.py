"""Finite-element structural models: a clamped Euler-Bernoulli beam and a clamped 3-D truss boom.

Both return a sparse :class:`~lmispr.plants.second_order.SecondOrderModel`
with consistent mass and Rayleigh damping ``D = alpha M + beta K``, where
``alpha`` and ``beta`` give the damping ratio ``zeta`` at two reference
frequencies (``zeta_i = alpha / (2 w_i) + beta w_i / 2``).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import scipy.sparse as sp

from ..systems import as_real_number
from .second_order import SecondOrderModel

__all__ = ["fe_beam", "fe_plate", "fe_truss", "rayleigh_coefficients", "CANTILEVER_BETA_L"]

#: ``beta_n L`` of the clamped-free Euler-Bernoulli beam, ``w_n = (beta_n L)^2 sqrt(EI / (rho A L^4))``.
CANTILEVER_BETA_L = (1.87510406871196, 4.69409113297417, 7.85475743823761, 10.9955407348755, 14.1371683910465)


def _int(x, name: str, lo: int) -> int:
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)) or x < lo:
        raise ValueError(f"{name} must be an integer >= {lo}, found {x!r}")
    return int(x)


def rayleigh_coefficients(zeta: float, w1: float, w2: float) -> tuple[float, float]:
    """``(alpha, beta)`` with damping ratio ``zeta`` at ``w1`` and ``w2`` (rad/s).

    Examples
    --------
    >>> a, b = rayleigh_coefficients(0.01, 1.0, 10.0)
    >>> round(a / 2 + b / 2, 12), round(a / 20 + 5 * b, 12)
    (0.01, 0.01)
    """
    zeta = as_real_number(zeta, "zeta", nonnegative=True)
    w1 = as_real_number(w1, "w1", positive=True)
    w2 = as_real_number(w2, "w2", positive=True)
    if w1 == w2:
        raise ValueError(f"w1 and w2 must differ, found {w1} twice")
    beta = 2.0 * zeta / (w1 + w2)
    return beta * w1 * w2, beta


def _positions(at: Sequence[float] | float, name: str, n_el: int) -> list[int]:
    vals = [at] if np.ndim(at) == 0 else list(at)
    if not vals:
        raise ValueError(f"{name} must name at least one position, found none")
    nodes = []
    for v in vals:
        x = as_real_number(v, name)
        if not 0.0 < x <= 1.0:
            raise ValueError(f"{name} must be fractions of the length in (0, 1], found {x}")
        nodes.append(int(round(x * n_el)) or 1)
    return nodes


def fe_beam(n_elements: int = 100, *, length: float = 1.0, EI: float = 1.0, rho_A: float = 1.0, zeta: float = 0.01,
            damping_modes: tuple[int, int] = (1, 4), actuators: Sequence[float] | float = 1.0,
            sensors: Sequence[float] | float | None = None, name: str | None = None) -> SecondOrderModel:
    """A clamped-free (cantilever) Euler-Bernoulli beam of Hermite cubic elements.

    Two DOFs per node, the transverse displacement ``w`` and the rotation
    ``theta``; node 0 is clamped, so ``N = 2 n_elements``. Element
    matrices: ``EI/h^3 [[12, 6h, -12, 6h], [6h, 4h^2, -6h, 2h^2], ...]`` and
    the consistent mass ``rho_A h / 420 [[156, 22h, 54, -13h], ...]``.
    Rayleigh damping gives ``zeta`` at the analytic frequencies of the
    modes ``damping_modes`` (1-based).

    Parameters
    ----------
    n_elements : int
        Number of elements (default 100).
    length, EI, rho_A : float
        Length (m), bending stiffness (N m^2), mass per length (kg/m).
    zeta : float
        Damping ratio at the two reference modes (default 0.01).
    damping_modes : (int, int)
        The reference modes of the Rayleigh damping (default modes 1 and 4).
    actuators : float or sequence of float
        Positions of the transverse force actuators, as fractions of the
        length, snapped to the nearest node (default the tip, 1.0).
    sensors : float or sequence or None
        Positions of the transverse velocity sensors, one per actuator.
        None (default) is collocated (``Cv = B'``); e.g. ``actuators=0.5,
        sensors=1.0`` is the non-collocated force at mid-span with the
        velocity at the tip.

    Returns
    -------
    SecondOrderModel
        Sparse (CSC), named ``fe-beam-<N>`` by default; the metadata record
        the geometry, the analytic frequencies and ``alpha``, ``beta``.

    Examples
    --------
    >>> m = fe_beam(100)
    >>> m.n_dof, m.collocated
    (200, True)
    >>> import scipy.linalg as sla
    >>> w = np.sqrt(sla.eigh(m.K.toarray(), m.M.toarray(), eigvals_only=True, subset_by_index=[0, 4]))
    >>> bool(np.max(np.abs(w / np.array(m.metadata["analytic_frequencies"]) - 1)) < 1e-4)
    True
    """
    ne = _int(n_elements, "n_elements", 1)
    L = as_real_number(length, "length", positive=True)
    EI = as_real_number(EI, "EI", positive=True)
    rA = as_real_number(rho_A, "rho_A", positive=True)
    h = L / ne
    ke = EI / h ** 3 * np.array([[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                                 [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]])
    me = rA * h / 420 * np.array([[156, 22 * h, 54, -13 * h], [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                                  [54, 13 * h, 156, -22 * h], [-13 * h, -3 * h * h, -22 * h, 4 * h * h]])
    # global DOFs 2 e .. 2 e + 3 of element e; node 0 (DOFs 0, 1) is removed
    e = np.arange(ne)
    dofs = (2 * e)[:, None] + np.arange(4)[None, :] - 2          # -2: clamped DOFs drop out
    rows = np.repeat(dofs, 4, axis=1).ravel()
    cols = np.tile(dofs, (1, 4)).ravel()
    keep = (rows >= 0) & (cols >= 0)
    N = 2 * ne
    K = sp.csc_matrix((np.tile(ke.ravel(), ne)[keep], (rows[keep], cols[keep])), shape=(N, N))
    M = sp.csc_matrix((np.tile(me.ravel(), ne)[keep], (rows[keep], cols[keep])), shape=(N, N))
    beta_l = list(CANTILEVER_BETA_L)
    while len(beta_l) < max(damping_modes):
        beta_l.append((2 * len(beta_l) + 1) * math.pi / 2)
    c = math.sqrt(EI / (rA * L ** 4))
    wa = [b * b * c for b in beta_l]
    i1, i2 = (int(damping_modes[0]), int(damping_modes[1]))
    alpha, beta = rayleigh_coefficients(zeta, wa[i1 - 1], wa[i2 - 1])
    D = (alpha * M + beta * K).tocsc()
    act = _positions(actuators, "actuators", ne)
    B = sp.csc_matrix((np.ones(len(act)), ([2 * (k - 1) for k in act], list(range(len(act))))),
                      shape=(N, len(act)))
    Cv = None
    if sensors is not None:
        sen = _positions(sensors, "sensors", ne)
        if len(sen) != len(act):
            raise ValueError(f"sensors must give one position per actuator ({len(act)}), found {len(sen)}")
        Cv = sp.csc_matrix((np.ones(len(sen)), (list(range(len(sen))), [2 * (k - 1) for k in sen])),
                           shape=(len(sen), N))
    meta = {"generator": "fe_beam", "n_elements": ne, "length": L, "EI": EI, "rho_A": rA, "zeta": float(zeta),
            "damping_modes": [i1, i2], "alpha": alpha, "beta": beta,
            "actuator_nodes": act, "sensor_nodes": None if sensors is None else _positions(sensors, "sensors", ne),
            "analytic_frequencies": [b * b * c for b in CANTILEVER_BETA_L],
            "dof_order": "[w_1, theta_1, ..., w_n, theta_n] (node 0 clamped)"}
    return SecondOrderModel(M, D, K, B, Cv=Cv, name=name or f"fe-beam-{N}", metadata=meta)


def _bar_assembly(xyz: np.ndarray, bars: np.ndarray, gmap: np.ndarray, N: int, EA: float,
                  rho_A: float) -> tuple[sp.csc_matrix, sp.csc_matrix]:
    """``(K, M)`` of pin-jointed bars (consistent mass) on the free DOFs ``gmap[3 node + axis] >= 0``."""
    d = xyz[bars[:, 1]] - xyz[bars[:, 0]]
    ln = np.linalg.norm(d, axis=1)
    u = d / ln[:, None]
    kb = (EA / ln)[:, None, None] * np.einsum("ij,ik->ijk", u, u)           # 3 x 3 per bar
    ke = np.block([[kb, -kb], [-kb, kb]])
    mm = (rho_A * ln / 6.0)[:, None, None] * np.eye(3)[None]
    me = np.block([[2 * mm, mm], [mm, 2 * mm]])
    gd = gmap[np.hstack([3 * bars[:, :1] + np.arange(3), 3 * bars[:, 1:] + np.arange(3)])]
    rows = np.repeat(gd, 6, axis=1).ravel()
    cols = np.tile(gd, (1, 6)).ravel()
    keep = (rows >= 0) & (cols >= 0)
    K = sp.csc_matrix((ke.ravel()[keep], (rows[keep], cols[keep])), shape=(N, N))
    M = sp.csc_matrix((me.ravel()[keep], (rows[keep], cols[keep])), shape=(N, N))
    K = ((K + K.T) * 0.5).tocsc()
    M = ((M + M.T) * 0.5).tocsc()
    K.eliminate_zeros()                 # axis-aligned bars leave exact zeros: they would only add fill
    M.eliminate_zeros()
    return K, M


def fe_truss(n_bays: int = 10, *, bay: float = 1.0, width: float = 1.0, EA: float = 1e4, rho_A: float = 1.0,
             zeta: float = 0.01, actuator_stations: Sequence[int] | None = None,
             sensors: str = "collocated", name: str | None = None) -> SecondOrderModel:
    """A 3-D truss boom clamped at its base, with collocated force actuators.

    ``n_bays`` cubic bays of length ``bay`` along ``z``; each station has four
    corner nodes (a square of side ``width``) joined by longerons, battens,
    one face diagonal per side face and bay, and one cross-section
    diagonal. Bars have axial stiffness ``EA`` and consistent mass
    (``rho_A l / 6 [[2 I, I], [I, 2 I]]`` per bar). Station 0 is clamped,
    so ``N = 12 n_bays``. Rayleigh damping gives ``zeta`` at the first and
    fourth natural frequencies (computed for ``n_dof <= 3000``; else at
    ``sqrt(EA / rho_A) / (n_bays bay)`` and ten times it).

    Parameters
    ----------
    n_bays : int
        Number of bays (default 10).
    actuator_stations : sequence of int, optional
        Stations (1..n_bays) carrying actuators: at each, two forces at
        corner node 0 (``x`` and ``y``) and one at corner node 2 (``x``). Default:
        the tip and the middle station (six actuators).
    sensors : {"collocated"}
        Collocated velocity sensors (``Cv = B'``).

    Examples
    --------
    >>> m = fe_truss(4)
    >>> m.n_dof, m.n_inputs, m.collocated
    (48, 6, True)
    """
    nb = _int(n_bays, "n_bays", 1)
    a = as_real_number(bay, "bay", positive=True)
    wdt = as_real_number(width, "width", positive=True)
    EA = as_real_number(EA, "EA", positive=True)
    rA = as_real_number(rho_A, "rho_A", positive=True)
    if sensors != "collocated":
        raise ValueError(f"sensors must be 'collocated', found {sensors!r}")
    corners = np.array([[0, 0], [wdt, 0], [wdt, wdt], [0, wdt]], dtype=float)
    xyz = np.array([[corners[c, 0], corners[c, 1], s * a] for s in range(nb + 1) for c in range(4)])

    def node(s: int, c: int) -> int:
        return 4 * s + (c % 4)

    bars = []
    for s in range(nb + 1):
        for c in range(4):
            if s > 0:
                bars.append((node(s, c), node(s, c + 1)))          # battens
        if s > 0:
            bars.append((node(s, 0), node(s, 2)))                  # cross-section diagonal
    for s in range(nb):
        for c in range(4):
            bars.append((node(s, c), node(s + 1, c)))              # longerons
            bars.append((node(s, c), node(s + 1, c + 1)) if s % 2 == 0 else (node(s, c + 1), node(s + 1, c)))
    bars = np.array(bars)
    nbar = len(bars)
    N = 12 * nb
    K, M = _bar_assembly(xyz, bars, np.arange(3 * len(xyz)) - 12, N, EA, rA)       # station 0 clamped
    if N <= 3000:
        import scipy.linalg as sla

        w = np.sqrt(np.maximum(sla.eigh(K.toarray(), M.toarray(), eigvals_only=True, subset_by_index=[0, 3]), 0))
        w1, w4 = float(w[0]), float(w[3])
    else:
        w1 = math.sqrt(EA / rA) / (nb * a)
        w4 = 10 * w1
    alpha, beta = rayleigh_coefficients(zeta, w1, w4)
    D = (alpha * M + beta * K).tocsc()
    stations = sorted({nb, max(1, (nb + 1) // 2)}) if actuator_stations is None else \
        [_int(s, "actuator_stations", 1) for s in actuator_stations]
    for s in stations:
        if s > nb:
            raise ValueError(f"actuator_stations must be in 1..{nb}, found {s}")
    rws = []
    for s in stations:
        rws += [3 * node(s, 0) + 0 - 12, 3 * node(s, 0) + 1 - 12, 3 * node(s, 2) + 0 - 12]
    B = sp.csc_matrix((np.ones(len(rws)), (rws, list(range(len(rws))))), shape=(N, len(rws)))
    meta = {"generator": "fe_truss", "n_bays": nb, "bay": a, "width": wdt, "EA": EA, "rho_A": rA,
            "zeta": float(zeta), "alpha": alpha, "beta": beta, "n_bars": int(nbar), "actuator_stations": stations,
            "reference_frequencies": [w1, w4]}
    return SecondOrderModel(M, D, K, B, name=name or f"fe-truss-{N}", metadata=meta)


def fe_plate(nx: int = 8, ny: int | None = None, *, cell: float = 1.0, depth: float = 1.0, EA: float = 1e4,
             rho_A: float = 1.0, zeta: float = 0.01, clamped: str = "edge", actuators: int = 4,
             name: str | None = None) -> SecondOrderModel:
    """A double-layer grid (a "truss plate"): ``nx x ny`` cubic cells of bars, one edge or all edges clamped.

    Two layers of ``(nx + 1) x (ny + 1)`` nodes, ``depth`` apart; every
    cell is a cube of side ``cell`` (``depth`` high) whose 12 edges are bars
    and whose 6 faces each carry one diagonal bar, so every cell is a
    triangulated convex polyhedron (rigid, by Dehn's theorem) and cells
    share faces: with the clamped nodes removed ``K`` is positive definite.
    Bars have axial stiffness ``EA`` and consistent mass (as
    :func:`fe_truss`). ``N = 6 (nx + 1)(ny + 1)`` minus the clamped DOFs.
    Rayleigh damping gives ``zeta`` at the first and fourth natural
    frequencies (computed by shift-invert ``eigsh``).

    Unlike a slender beam or boom, whose scaled ``lambda_min(K)`` falls like
    ``(h / L)^4`` with the element count, a plate of ``n x n`` cells keeps
    it near ``n^-4`` while its DOF grow like ``n^2``: about ``1e-9`` at
    ``10^5`` DOF, so its low modes are resolved in double precision.

    Parameters
    ----------
    nx, ny : int
        Cells along ``x`` and ``y`` (``ny`` defaults to ``nx``).
    clamped : {"edge", "all"}
        ``"edge"``: the nodes at ``x = 0`` (a cantilever plate); ``"all"``:
        the four edges.
    actuators : int
        Collocated vertical (``z``) force actuators on the top layer, spread
        over the free edge (``"edge"``) or the middle row (``"all"``), 1 to 16.

    Examples
    --------
    >>> m = fe_plate(4)
    >>> m.n_dof, m.n_inputs, m.collocated
    (120, 4, True)
    """
    nx = _int(nx, "nx", 1)
    ny = nx if ny is None else _int(ny, "ny", 1)
    a = as_real_number(cell, "cell", positive=True)
    h = as_real_number(depth, "depth", positive=True)
    EA = as_real_number(EA, "EA", positive=True)
    rA = as_real_number(rho_A, "rho_A", positive=True)
    if clamped not in ("edge", "all"):
        raise ValueError(f"clamped must be 'edge' or 'all', found {clamped!r}")
    na = _int(actuators, "actuators", 1)
    if na > 16:
        raise ValueError(f"actuators must be in 1..16, found {na}")

    def node(i: int, j: int, k: int) -> int:                 # k = 0 bottom, 1 top
        return 2 * (i * (ny + 1) + j) + k

    nn = 2 * (nx + 1) * (ny + 1)
    xyz = np.zeros((nn, 3))
    for i in range(nx + 1):
        for j in range(ny + 1):
            for k in range(2):
                xyz[node(i, j, k)] = (i * a, j * a, k * h)
    bars = set()

    def bar(p: int, q: int) -> None:
        bars.add((min(p, q), max(p, q)))

    for i in range(nx + 1):
        for j in range(ny + 1):
            bar(node(i, j, 0), node(i, j, 1))                              # verticals
            for k in range(2):
                if i < nx:
                    bar(node(i, j, k), node(i + 1, j, k))                  # chords along x
                if j < ny:
                    bar(node(i, j, k), node(i, j + 1, k))                  # chords along y
                if i < nx and j < ny:                                      # in-plane diagonal of a layer face
                    bar(node(i, j, k), node(i + 1, j + 1, k)) if (i + j) % 2 == 0 else \
                        bar(node(i + 1, j, k), node(i, j + 1, k))
            if i < nx:                                                     # x-z face diagonal
                bar(node(i, j, 0), node(i + 1, j, 1)) if (i + j) % 2 == 0 else bar(node(i, j, 1), node(i + 1, j, 0))
            if j < ny:                                                     # y-z face diagonal
                bar(node(i, j, 0), node(i, j + 1, 1)) if (i + j) % 2 == 0 else bar(node(i, j, 1), node(i, j + 1, 0))
    bars_a = np.array(sorted(bars))
    if clamped == "edge":
        fixed_nodes = [node(0, j, k) for j in range(ny + 1) for k in range(2)]
    else:
        fixed_nodes = sorted({node(i, j, k) for i in range(nx + 1) for j in range(ny + 1) for k in range(2)
                              if i in (0, nx) or j in (0, ny)})
    free = np.ones(3 * nn, dtype=bool)
    for p in fixed_nodes:
        free[3 * p:3 * p + 3] = False
    gmap = np.full(3 * nn, -1, dtype=np.int64)
    gmap[free] = np.arange(int(free.sum()))
    N = int(free.sum())
    if N == 0:
        raise ValueError("fe_plate: every node is clamped (increase nx or ny)")
    K, M = _bar_assembly(xyz, bars_a, gmap, N, EA, rA)
    if N <= 600:
        import scipy.linalg as sla

        lam = sla.eigh(K.toarray(), M.toarray(), eigvals_only=True, subset_by_index=[0, min(3, N - 1)])
    else:
        from scipy.sparse.linalg import eigsh

        from ..certify.structure.witness import start_vector

        from ..sparse_factor import shift_invert_operator

        lam = np.sort(eigsh(K, k=4, M=M, sigma=0.0, which="LM", return_eigenvectors=False, v0=start_vector(N),
                            OPinv=shift_invert_operator(K, M, 0.0, "K")))
    w = np.sqrt(np.maximum(lam, 0.0))
    w1, w4 = float(w[0]), float(w[-1])
    alpha, beta = rayleigh_coefficients(zeta, w1, w4 if w4 > w1 else 10 * w1)
    D = (alpha * M + beta * K).tocsc()
    # actuators: vertical forces on top nodes, spread along the free edge (or the middle row)
    ii = nx if clamped == "edge" else max(1, nx // 2)
    js = sorted({int(round(t)) for t in np.linspace(0 if clamped == "edge" else 1, ny if clamped == "edge" else ny - 1,
                                                    na)})
    rws = [int(gmap[3 * node(ii, j, 1) + 2]) for j in js]
    rws = [r for r in rws if r >= 0]
    if not rws:
        raise ValueError("fe_plate: no free node for the actuators (increase nx or ny)")
    B = sp.csc_matrix((np.ones(len(rws)), (rws, list(range(len(rws))))), shape=(N, len(rws)))
    meta = {"generator": "fe_plate", "nx": nx, "ny": ny, "cell": a, "depth": h, "EA": EA, "rho_A": rA,
            "zeta": float(zeta), "alpha": alpha, "beta": beta, "n_bars": int(len(bars_a)), "clamped": clamped,
            "actuator_nodes": [[ii, j] for j in js], "reference_frequencies": [w1, w4]}
    return SecondOrderModel(M, D, K, B, name=name or f"fe-plate-{N}", metadata=meta)
