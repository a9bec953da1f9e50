"""The objective of the SPR approximation: the weighted H2 distance to a reference controller as a quadratic in the Ritz coefficients."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg as sla

from ...h2 import h2_norm
from ...matrix_equations import SylvesterSolver
from ...parameterizations.ritz import ritz_realization
from ...plant import GeneralizedPlant, as_kp
from ...systems import StateSpaceData, as_controller
from ..lqg import design_h2_optimal
from ..result import NotApplicable
from ._ss import append_inputs, kron_eye_left, kron_eye_right, series, static, transpose

__all__ = ['Reference', 'as_reference', 'ApproxObjective', 'quadrature']


def quadrature(poles: np.ndarray, n_grid: int) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies and weights for ``(1/pi) int_0^inf f(w) dw`` of a strictly proper ``|F|^2``.

    Log-spaced points from ``1e-3`` times the slowest to ``1e3`` times the
    fastest pole, refined around every lightly damped pole, with the
    trapezoidal rule and the two tails (``f`` constant below, ``f ~ 1/w^2``
    above).
    """
    mag = np.abs(poles)
    mag = mag[mag > 1e-12 * max(1.0, float(mag.max(initial=1.0)))]
    lo, hi = (1e-3 * mag.min(), 1e3 * mag.max()) if mag.size else (1e-3, 1e3)
    pts = [np.geomspace(lo, hi, n_grid)]
    for lam in poles:
        wn, sig = abs(lam.imag), abs(lam.real)
        if wn > 0 and sig < 0.5 * abs(lam):
            pts.append(wn + sig * np.linspace(-12.0, 12.0, 97))
    w = np.unique(np.concatenate(pts))
    w = w[(w >= lo) & (w <= hi)]
    wts = np.zeros_like(w)
    dw = np.diff(w)
    wts[:-1] += 0.5 * dw
    wts[1:] += 0.5 * dw
    wts[0] += w[0]
    wts[-1] += w[-1]
    return w, wts / np.pi


@dataclass
class Reference:
    Ac: np.ndarray
    Bc: np.ndarray
    Cc: np.ndarray
    Kp: np.ndarray | None
    J2: float
    method: str


def as_reference(reference: Any, plant: GeneralizedPlant) -> Reference:
    if reference is None:
        try:
            reference = design_h2_optimal(plant, certify=False)
        except ValueError as exc:
            raise NotApplicable(f"the H2-optimal reference controller does not exist on {plant.name!r}: {exc}") from exc
    if isinstance(reference, tuple) and len(reference) == 2:
        ctrl, Kp = reference
    else:
        ctrl, Kp = reference, getattr(reference, "Kp", None)
    Ac, Bc, Cc = as_controller(ctrl, "reference")
    if Bc.shape[1] != plant.p or Cc.shape[0] != plant.m:
        raise ValueError(f"reference must map {plant.p} measurements to {plant.m} controls, "
                         f"found Bc with {Bc.shape[1]} columns and Cc with {Cc.shape[0]} rows")
    if Kp is None and plant.Cp is not None:
        raise ValueError(f"plant {plant.name!r} has Cp, so the reference needs its Kp")
    K = None if Kp is None or plant.Cp is None else as_kp(Kp, plant.m)
    J2 = h2_norm(plant, (Ac, Bc, Cc), K)
    if not np.isfinite(J2):
        raise ValueError("the reference controller does not stabilise the plant")
    return Reference(Ac, Bc, Cc, K, J2, getattr(reference, "method", "given"))


class ApproxObjective:
    """``||W_o (K_ref - G) W_i||^2 = theta' G theta - 2 c' theta + r0`` with ``theta = vec(Cc)``."""

    def __init__(self, plant: GeneralizedPlant, ref: Reference, weight: str, evaluation: str, n_grid: int):
        P = plant if ref.Kp is None else plant.prewrap(ref.Kp)
        m, p = plant.m, plant.p
        self.m, self.p = m, p
        Ar, Br, Cr = ref.Ac, ref.Bc, ref.Cc
        if weight == "closed-loop":
            Acl = np.block([[P.A, -P.B2 @ Cr], [Br @ P.C2, Ar]])
            nr = Ar.shape[0]
            Wi = StateSpaceData(Acl, np.vstack([P.B1, Br @ P.D21]), np.hstack([P.C2, np.zeros((p, nr))]), P.D21)
            Wo = StateSpaceData(Acl, np.vstack([P.B2, np.zeros((nr, m))]), np.hstack([P.C1, -P.D12 @ Cr]), P.D12)
            # vec(Wo E Wi) = (Wi^T (x) Wo) vec(E) = (Wi^T (x) I)(I (x) Wo) vec(E)
            self.omega = series(kron_eye_left(p, Wo), kron_eye_right(transpose(Wi), P.nz))
            self._wi, self._wo = Wi, Wo
        elif weight == "none":
            self.omega = static(np.eye(m * p))
            self._wi = self._wo = None
        else:
            raise ValueError(f"weight must be 'closed-loop' or 'none', found {weight!r}")
        nr = Ar.shape[0]
        self.vecK = StateSpaceData(np.kron(np.eye(p), Ar), Br.reshape(-1, 1, order="F"), np.kron(np.eye(p), Cr),
                        np.zeros((m * p, 1)))
        self.ref = ref
        self.weight = weight
        ref_stable = nr == 0 or float(np.max(np.linalg.eigvals(Ar).real)) < 0
        if evaluation == "auto":
            evaluation = "gramian" if ref_stable else "grid"
        elif evaluation == "gramian" and not ref_stable:
            raise ValueError("evaluation='gramian' needs a stable reference controller; use 'grid' or 'auto'")
        elif evaluation not in ("gramian", "grid"):
            raise ValueError(f"evaluation must be 'auto', 'gramian' or 'grid', found {evaluation!r}")
        if evaluation == "grid" and weight == "none":
            if nr and np.min(np.abs(np.linalg.eigvals(Ar).real)) < 1e-9 * max(1.0, np.abs(np.linalg.eigvals(Ar)).max()):
                raise NotApplicable("the reference controller has poles on the imaginary axis, so its L2 distance "
                                    "to any Ritz controller is infinite; use weight='closed-loop'")
        self.evaluation = evaluation
        self.n_grid = int(n_grid)
        if evaluation == "gramian":
            # Psi = Omega X: only the X-block of its observability Gramian enters B_Psi' Q B_Psi, and
            # Omega's own Gramian is the same for every pole, so it is computed once here.
            Om = self.omega
            if Om.A.shape[0]:
                if not float(np.max(np.linalg.eigvals(Om.A).real)) < 0:
                    raise ValueError("the closed loop of the reference controller is not stable")
                Qoo = sla.solve_continuous_lyapunov(Om.A.T, -Om.C.T @ Om.C)
                self._R = Om.B.T @ (0.5 * (Qoo + Qoo.T)) + Om.D.T @ Om.C
                # The Schur form of the fixed Om.A (about 4n states) is computed once for all poles.
                self._sylvester = SylvesterSolver(Om.A)
            self._DD = Om.D.T @ Om.D

    def _phi(self, a: float, N: int) -> StateSpaceData:
        Ac1, Bc1 = ritz_realization(a, N)
        mp = self.m * self.p
        I = np.eye(mp)
        return StateSpaceData(np.kron(Ac1.T, I), np.eye(N * mp), np.kron(Bc1.T, I), np.zeros((mp, N * mp)))

    def quadratic(self, a: float, N: int) -> tuple[np.ndarray, np.ndarray, float]:
        """``(G, c, r0)`` at pole ``a`` and order ``N``."""
        X = append_inputs(self._phi(a, N), self.vecK)
        k = N * self.m * self.p
        if self.evaluation == "gramian":
            # Observability Gramian of Psi = [[A_X, 0], [B_Om C_X, A_Om]], C_Psi = [D_Om C_X, C_Om]:
            #   A_X' Y + Y A_Om = -C_X' (B_Om' Q_OmOm + D_Om' C_Om)                      (cross block)
            #   A_X' Z + Z A_X  = -(C_X' B_Om' Y' + Y B_Om C_X + C_X' D_Om' D_Om C_X)     (X block)
            # and M = B_X' Z B_X.
            Om = self.omega
            rhs = X.C.T @ self._DD @ X.C
            if Om.A.shape[0]:
                Y = self._sylvester.solve(X.A.T, -X.C.T @ self._R)
                YBC = Y @ Om.B @ X.C
                rhs = rhs + YBC + YBC.T
            Z = sla.solve_continuous_lyapunov(X.A.T, -rhs)
            M = X.B.T @ (0.5 * (Z + Z.T)) @ X.B
        else:
            poles = np.concatenate([np.linalg.eigvals(self.omega.A) if self.omega.A.size else np.zeros(0),
                                    np.linalg.eigvals(self.ref.Ac) if self.ref.Ac.size else np.zeros(0),
                                    [-a + 0j]])
            w, wts = quadrature(poles, self.n_grid)
            Mw = self.response(w, a, N)
            M = np.einsum("k,kij,kil->jl", wts, Mw.conj(), Mw).real
        M = 0.5 * (M + M.T)
        return M[:k, :k], M[:k, k], float(M[k, k])

    def response(self, w: np.ndarray, a: float, N: int) -> np.ndarray:
        """``Omega(jw) [Phi(jw), vec K_ref(jw)]`` on the grid ``w`` (shape ``(len(w), nz nw, k + 1)``)."""
        X = append_inputs(self._phi(a, N), self.vecK).freqresp(w)
        if self._wi is None:
            return X
        Wi = self._wi.freqresp(w)
        Wo = self._wo.freqresp(w)
        Om = np.stack([np.kron(Wi[i].T, Wo[i]) for i in range(w.size)])
        return Om @ X

    def value(self, a: float, Cc: np.ndarray) -> float:
        """The objective at pole ``a`` and coefficients ``Cc`` (by the same evaluation)."""
        Cc = np.atleast_2d(Cc)
        N = Cc.shape[1] // self.m
        G, c, r0 = self.quadratic(a, N)
        th = Cc.reshape(-1, order="F")
        return float(th @ G @ th - 2 * c @ th + r0)
