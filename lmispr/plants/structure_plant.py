"""The paper's generalized plant of a second-order structure, on a modal design model or on the full model.

:func:`modal_model` computes the lowest ``k`` modes of ``(K, M)`` with the
sparse shift-invert eigensolver and returns the modal
:class:`~lmispr.plants.second_order.SecondOrderModel` (``M = I``, ``K =
diag(w_i^2)``, ``D = Phi' D Phi``, ``B = Phi' B``, ``Cq = Cq Phi``, ``Cv =
Cv Phi``), with the static correction of the truncated modes, ``Cq (K^-1 -
Phi Omega^-2 Phi') B``, recorded (it is a feedthrough of the *position*
outputs; it is zero for the collocated rate sensor, whose static response is
zero, so the design model does not use it for that channel).

:func:`from_second_order` builds the generalized plant of eq. (4) of Forbes
and Damaren (2011) in the state ``x = [q; q']`` of a (small or modal)
second-order model:

* ``w = [w_f; w_n]``: a force disturbance ``force * w_f`` entering with the
  control (``M q'' + D q' + K q = B (u + force w_f)``) and the sensor noise
  ``y = Cq q + Cv q' + noise * w_n``;
* ``z = [position * B' q; rate * B' q'; control * u]``: the collocated
  displacements and rates at the actuators and the command;
* ``Cp = [B', 0]`` (the collocated position loop ``u = -Kp B' q + ...``) when
  the stiffness is singular (rigid-body modes), else None.

This is the form of the manipulator plants (:class:`ManipulatorWeights`):
``D12' C1 = 0`` and ``D21 B1' = 0`` hold.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import scipy.sparse as sp

from ..plant import GeneralizedPlant
from ..systems import as_real_number
from .second_order import SecondOrderModel

__all__ = ["FULL_PLANT_MAX_DOF", "StructureWeights", "ModalModel", "fe_beam_plant", "fe_truss_plant", "modal_model",
           "static_augmented_model", "from_second_order"]


@dataclass(frozen=True)
class StructureWeights:
    """Weights of the structural H2 index (see the module docstring).

    Defaults (chosen for the unit cantilever of :func:`lmispr.plants.fe_beam`,
    ``EI = rho A = L = 1``, and documented as a starting point, not fitted):
    ``position = 1`` (1/m), ``rate = 1`` (s/m), ``control = 1`` (1/N),
    ``force = 1`` (N, the disturbance intensity at each actuator) and
    ``noise = 0.1`` (m/s, the rate-sensor noise).

    Examples
    --------
    >>> StructureWeights().noise
    0.1
    >>> StructureWeights(control=0.0)
    Traceback (most recent call last):
    ...
    ValueError: weights.control must be > 0, found 0
    """

    position: float = 1.0
    rate: float = 1.0
    control: float = 1.0
    force: float = 1.0
    noise: float = 0.1

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            strict = f.name in ("control", "noise")
            x = as_real_number(v, f"weights.{f.name}", nonnegative=True)
            if strict and not x > 0:
                raise ValueError(f"weights.{f.name} must be > 0, found {x:g}")
            object.__setattr__(self, f.name, x)

    def to_dict(self) -> dict[str, float]:
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}


@dataclass(frozen=True, eq=False)
class ModalModel:
    """The modal design model of :func:`modal_model`.

    Attributes
    ----------
    model : SecondOrderModel
        ``k`` DOFs, ``M = I``.
    frequencies : numpy.ndarray
        ``w_i`` (rad/s).
    Phi : numpy.ndarray
        The mass-normalised mode shapes (``N x k``).
    static_correction : numpy.ndarray or None
        ``Cq (K^-1 - Phi Omega^-2 Phi') B`` (None for ``Cq = 0`` or a singular ``K``).
    residual_rel : float
        ``max_i ||K phi_i - w_i^2 M phi_i|| / (||K phi_i|| + w_i^2 ||M phi_i||)``.
    seconds : float
    n_static : int
        The static-correction vectors appended to the ``k`` modes (:func:`static_augmented_model`; 0 for
        :func:`modal_model`). ``model``, ``frequencies`` and ``Phi`` then have ``k + n_static`` columns.
    static_fraction : float or None
        :func:`static_augmented_model` only: ``||B' R B||_2 / ||B' K^-1 B||_2`` with ``R = K^-1 - Phi
        Omega^-2 Phi'``, the share of the static compliance at the actuators carried by the truncated modes.
    """

    model: SecondOrderModel
    frequencies: np.ndarray
    Phi: np.ndarray
    static_correction: np.ndarray | None
    residual_rel: float
    seconds: float
    n_static: int = 0
    static_fraction: float | None = None


def _static_solution(model: SecondOrderModel) -> np.ndarray:
    """``K^-1 B`` (``K > 0``) by a budgeted sparse LU with three steps of iterative refinement.

    The refinement matters: plain SuperLU's ``K^-1 B`` was off by 1e-3 on the 10^4-DOF beam.
    """
    from ..sparse_factor import budgeted_splu

    K, B = model.sparse("K"), model.dense("B")
    lu = budgeted_splu(K, "K", diag_pivot_thresh=0.0)                # memory estimated before allocating
    X = np.asarray(lu.solve(B), dtype=float).reshape(B.shape)
    for _ in range(3):
        X = X + np.asarray(lu.solve(B - K @ X), dtype=float).reshape(B.shape)
    return X


def modal_model(model: SecondOrderModel, k: int, *, static_correction: bool = True) -> ModalModel:
    """The lowest ``k`` modes as a modal second-order model (shift-invert ``eigsh``).

    Examples
    --------
    >>> from lmispr.plants import fe_beam
    >>> mm = modal_model(fe_beam(200), 4)
    >>> mm.model.n_dof, [round(float(w), 3) for w in mm.frequencies[:2]], bool(mm.residual_rel < 1e-6)
    (4, [3.516, 22.034], True)
    """
    from ..certify.structure.witness import lowest_modes

    t0 = time.perf_counter()
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 1 <= k < model.n_dof:
        raise ValueError(f"k must be an integer in 1..{model.n_dof - 1}, found {k!r}")
    lam, Phi = lowest_modes(model, int(k))
    K, M = model.sparse("K"), model.sparse("M")
    KP, MP = K @ Phi, M @ Phi
    res = np.linalg.norm(KP - MP * lam, axis=0)
    residual = float(np.max(res / (np.linalg.norm(KP, axis=0) + np.abs(lam) * np.linalg.norm(MP, axis=0))))
    if residual > 0.5:
        raise ValueError(f"modal_model: the eigensolver did not resolve the lowest {k} modes of {model.name} "
                         f"(relative residual {residual:.2g}): the stiffness is too ill-conditioned for double "
                         f"precision at N = {model.n_dof} DOF")
    if residual > 1e-3:
        import warnings

        warnings.warn(f"modal_model: relative eigen-residual {residual:.2g} for {model.name}: the lowest modes are "
                      f"resolved only roughly (ill-conditioned stiffness)", RuntimeWarning, stacklevel=2)
    lam = np.maximum(lam, 0.0)
    Dm = Phi.T @ (model.sparse("D") @ Phi)
    Bm = Phi.T @ model.dense("B")
    Cv = model.sparse("Cv") @ Phi
    Cq = None if model.Cq is None else model.sparse("Cq") @ Phi
    corr = None
    if static_correction and model.Cq is not None and lam[0] > 0:
        X = _static_solution(model)
        corr = np.asarray(model.sparse("Cq") @ X) - Cq @ (Bm / lam[:, None])
    mm = SecondOrderModel(np.eye(k), 0.5 * (Dm + Dm.T), np.diag(lam), Bm, Cq=Cq, Cv=Cv, Dff=model.Dff,
                          name=f"{model.name}-modal{k}",
                          metadata={"modal_of": model.name, "n_dof_full": model.n_dof, "modes": int(k)},
                          sym_rtol=1e-8)
    return ModalModel(mm, np.sqrt(lam), Phi, corr, residual, time.perf_counter() - t0)


def static_augmented_model(model: SecondOrderModel, k: int, *, modal: ModalModel | None = None,
                           drop_rtol: float = 1e-8, static_solution: np.ndarray | None = None) -> ModalModel:
    """The lowest ``k`` modes plus the static correction of the truncated ones, as a modal second-order model.

    The static correction of the modes beyond ``k`` (their residual
    flexibility) is ``R B`` with ``R = K^-1 - Phi Omega^-2 Phi'``. Written as a
    feedthrough it would make the plant's position outputs non-strictly proper
    (a ``D11`` from the force disturbance to the collocated displacement, so
    ``J2 = inf``, and ``D12' C1 != 0``), which the generalized plant of
    :func:`from_second_order` does not allow. Here it enters instead as ``m``
    extra Ritz vectors (modal truncation augmentation): the basis ``V = [Phi,
    R B]`` (``R B = K^-1 B - Phi Omega^-2 Phi' B`` is ``M``-orthogonal to
    ``Phi`` in exact arithmetic; it is re-orthogonalised twice and directions
    below ``drop_rtol`` of the largest are dropped), then the Rayleigh-Ritz
    pairs of ``(V'KV, V'MV)``. The model is again ``M = I``, ``K =
    diag(w_i^2)``, ``D = V'DV``, ``B = V'B``, ``Cv = Cv V``: second order and
    collocated when the full model is, so the paper's generalized plant form
    is unchanged. Because ``K^-1 B`` lies in the span of ``V``, the reduced
    static response ``B'V (V'KV)^-1 V'B`` equals ``B' K^-1 B`` (every output
    ``C q`` likewise): the design model is exact at DC, where the plain modal
    model misses ``C R B``.

    Parameters
    ----------
    model : SecondOrderModel
        With ``K`` nonsingular (no rigid-body mode): ``R`` needs ``K^-1``.
    k : int
        Modes kept.
    modal : ModalModel, optional
        A :func:`modal_model` of ``model`` with at least ``k`` modes (to reuse its eigensolve).
    drop_rtol : float
        Static directions whose ``M``-norm is below ``drop_rtol`` times the largest are dropped.
    static_solution : numpy.ndarray, optional
        ``K^-1 B`` when already computed (``N x m``); else one sparse LU of ``K`` and three steps of
        iterative refinement.

    Raises
    ------
    ValueError
        ``k`` out of range, a singular ``K`` (rigid modes), or a ``modal`` with fewer than ``k`` modes.

    Examples
    --------
    >>> import numpy as np
    >>> from lmispr.plants import fe_beam
    >>> a = static_augmented_model(fe_beam(20), 3)   # the unit cantilever's tip compliance is L^3 / (3 EI) = 1/3
    >>> a.model.n_dof, a.n_static
    (4, 1)
    >>> Br = a.model.dense("B"); dc = (Br.T @ np.linalg.solve(a.model.dense("K"), Br)).item()
    >>> bool(abs(dc - 1 / 3) < 1e-11), round(a.static_fraction, 5)      # the 3 modes alone miss 0.14 %
    (True, 0.00144)
    """
    import scipy.linalg as sla

    t0 = time.perf_counter()
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 1 <= k < model.n_dof:
        raise ValueError(f"k must be an integer in 1..{model.n_dof - 1}, found {k!r}")
    mm = modal if modal is not None else modal_model(model, int(k), static_correction=False)
    if mm.n_static or mm.Phi.shape[1] < k:
        raise ValueError(f"modal must be a plain modal_model with at least k = {k} modes, found "
                         f"{mm.Phi.shape[1]} modes and {mm.n_static} static vectors")
    Phi = mm.Phi[:, :k]
    lam = mm.frequencies[:k] ** 2
    if not lam[0] > 0:
        raise ValueError(f"static_augmented_model: K of {model.name} is singular (a rigid-body mode, w_1 = "
                         f"{mm.frequencies[0]:.3g}): the static correction needs K^-1")
    K, M, D = model.sparse("K"), model.sparse("M"), model.sparse("D")
    B = model.dense("B")
    X = _static_solution(model) if static_solution is None else static_solution
    X = np.asarray(X, dtype=float).reshape(B.shape)
    Bm = Phi.T @ B
    S = X - Phi @ (Bm / lam[:, None])                              # R B
    comp = B.T @ X
    comp = 0.5 * (comp + comp.T)
    frac = float(np.linalg.norm(B.T @ S, 2) / np.linalg.norm(comp, 2)) if np.any(comp) else 0.0
    for _ in range(2):                                              # M-orthogonal to Phi, to rounding
        S = S - Phi @ (Phi.T @ (M @ S))
    G = S.T @ (M @ S)
    g, U = np.linalg.eigh(0.5 * (G + G.T))
    keep = g > drop_rtol * max(float(g.max(initial=0.0)), 0.0)
    S = S @ (U[:, keep] / np.sqrt(g[keep]))
    V = np.hstack([Phi, S])
    Kr, Mr = V.T @ (K @ V), V.T @ (M @ V)
    mu, W = sla.eigh(0.5 * (Kr + Kr.T), 0.5 * (Mr + Mr.T))
    V = V @ W
    big = np.argmax(np.abs(V), axis=0)
    V = V * np.where(V[big, np.arange(V.shape[1])] < 0, -1.0, 1.0)
    mu = np.maximum(mu, 0.0)
    n = V.shape[1]
    Dr = V.T @ (D @ V)
    Cq = None if model.Cq is None else model.sparse("Cq") @ V
    red = SecondOrderModel(np.eye(n), 0.5 * (Dr + Dr.T), np.diag(mu), V.T @ B, Cq=Cq, Cv=model.sparse("Cv") @ V,
                           Dff=model.Dff, name=f"{model.name}-modal{k}s",
                           metadata={"modal_of": model.name, "n_dof_full": model.n_dof, "modes": int(k),
                                     "static_vectors": int(n - k)},
                           sym_rtol=1e-8)
    return ModalModel(red, np.sqrt(mu), V, None, mm.residual_rel, time.perf_counter() - t0 + mm.seconds,
                      n_static=int(n - k), static_fraction=frac)


def from_second_order(model: SecondOrderModel, weights: StructureWeights | None = None, *,
                      n_modes: int | None = None, name: str | None = None) -> GeneralizedPlant:
    """The generalized plant of a second-order model (see the module docstring).

    Parameters
    ----------
    model : SecondOrderModel
    weights : StructureWeights, optional
        Default ``StructureWeights()``.
    n_modes : int, optional
        Build it on the modal model of the lowest ``n_modes`` modes
        (:func:`modal_model`); None (default) uses ``model`` itself, which
        must then be small enough for a dense first-order form.
    name : str, optional

    Examples
    --------
    >>> from lmispr.plants import fe_beam
    >>> p = from_second_order(fe_beam(300), n_modes=6)
    >>> p.n, p.m, p.nw, p.nz, p.Cp is None
    (12, 1, 2, 3, True)
    """
    w = StructureWeights() if weights is None else weights
    if not isinstance(w, StructureWeights):
        raise TypeError(f"weights must be a StructureWeights, found {type(w).__name__}")
    meta: dict[str, Any] = {"second_order": model.name, "n_dof_full": model.n_dof, "weights": w.to_dict()}
    if n_modes is not None:
        mm = modal_model(model, n_modes, static_correction=False)        # the plant does not use the feedthrough
        src = mm.model
        meta.update({"design_model": "modal", "modes": int(n_modes), "frequencies": mm.frequencies.tolist(),
                     "modal_residual_rel": mm.residual_rel})
    else:
        src = model
        meta["design_model"] = "full"
    A, B, C, _ = src.to_first_order()
    n, m = A.shape[0], B.shape[1]
    N = n // 2
    Bt = src.dense("B").T                             # collocated position / rate rows
    Cpos = np.hstack([Bt, np.zeros((m, N))])
    Crate = np.hstack([np.zeros((m, N)), Bt])
    B1 = np.hstack([w.force * B, np.zeros((n, m))])
    C1 = np.vstack([w.position * Cpos, w.rate * Crate, np.zeros((m, n))])
    D12 = np.vstack([np.zeros((2 * m, m)), w.control * np.eye(m)])
    D21 = np.hstack([np.zeros((m, m)), w.noise * np.eye(m)])
    from ..certify.structure.definiteness import check_definite

    rigid = check_definite(src.sparse("K"), "K").holds is not True and _singular(src)
    meta["rigid_modes"] = bool(rigid)
    return GeneralizedPlant(A=A, B1=B1, B2=B, C1=C1, D12=D12, C2=C, D21=D21, Cp=Cpos if rigid else None,
                            name=name or (f"{model.name}" + (f"-modal{n_modes}" if n_modes else "")), metadata=meta)


def _singular(model: SecondOrderModel) -> bool:
    """True when ``(K, M)`` has an eigenvalue at rounding level of zero (a rigid-body mode)."""
    from ..certify.structure.witness import _lam_max, lowest_modes

    lam, _ = lowest_modes(model, 1)
    return bool(lam[0] <= 1e-10 * _lam_max(model))


#: The generalized plants of the study's ``fe-beam-N`` / ``fe-truss-N`` ids are the full models up to this
#: many DOF and the modal design model of ``n_modes`` modes beyond.
FULL_PLANT_MAX_DOF = 100


def fe_beam_plant(n_elements: int = 50, *, n_modes: int | None = None, noncollocated: bool = False,
                  zeta: float = 0.01) -> GeneralizedPlant:
    """The study plant ``fe-beam-N``: :func:`~lmispr.plants.fe.fe_beam` with ``N`` elements, as a generalized plant.

    Up to :data:`FULL_PLANT_MAX_DOF` DOF the full model; beyond, its modal
    design model with ``n_modes`` modes (default 10), so the study's
    methods run on the design model (verify on the full model with
    ``lmispr design <file>.mat``). ``noncollocated`` puts the force at
    mid-span with the velocity at the tip.

    Examples
    --------
    >>> fe_beam_plant(10).n, fe_beam_plant(500).n
    (40, 20)
    """
    from .fe import fe_beam

    m = fe_beam(n_elements, zeta=zeta, **({"actuators": 0.5, "sensors": 1.0} if noncollocated else {}))
    k = None if m.n_dof <= FULL_PLANT_MAX_DOF and n_modes is None else (n_modes or 10)
    return from_second_order(m, n_modes=k, name=f"fe-beam-{n_elements}")


def fe_truss_plant(n_bays: int = 10, *, n_modes: int | None = None, zeta: float = 0.01) -> GeneralizedPlant:
    """The study plant ``fe-truss-N``: :func:`~lmispr.plants.fe.fe_truss` with ``N`` bays (six collocated actuators).

    As :func:`fe_beam_plant`: the full model up to :data:`FULL_PLANT_MAX_DOF`
    DOF, else the modal design model (default 12 modes).

    Examples
    --------
    >>> p = fe_truss_plant(4)
    >>> p.n, p.m
    (96, 6)
    """
    from .fe import fe_truss

    m = fe_truss(n_bays, zeta=zeta)
    k = None if m.n_dof <= FULL_PLANT_MAX_DOF and n_modes is None else (n_modes or 12)
    return from_second_order(m, n_modes=k, name=f"fe-truss-{n_bays}")
