"""Input coercion and validation for LTI systems.

Every public entry point of lmispr funnels user input through this module, so
that bad input is rejected once, with a message that names the argument and
states the expected and the found value.

The helpers here accept ``control.StateSpace``, ``control.TransferFunction``,
``(A, B, C)`` (meaning ``D = 0``) and ``(A, B, C, D)`` tuples.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg as sla

__all__ = [
    "StateSpaceData",
    "as_real_number",
    "as_real_vector",
    "as_matrix",
    "as_square_matrix",
    "as_symmetric",
    "as_statespace_data",
    "as_controller",
    "is_hurwitz",
    "symmetrize",
]


def symmetrize(M: np.ndarray) -> np.ndarray:
    """Return the symmetric part ``0.5 * (M + M.T)``.

    Examples
    --------
    >>> import numpy as np
    >>> symmetrize(np.array([[1.0, 2.0], [0.0, 1.0]]))
    array([[1., 1.],
           [1., 1.]])
    """
    M = np.asarray(M, dtype=float)
    return 0.5 * (M + M.T)


def as_real_number(x: Any, name: str, *, positive: bool = False, nonnegative: bool = False,
                   integer: bool = False) -> float:
    """Check that ``x`` is one finite real number (not a bool, string or array) and return it.

    Parameters
    ----------
    x : int or float
        The value.
    name : str
        The argument name used in error messages.
    positive, nonnegative : bool
        Require ``x > 0`` or ``x >= 0``.
    integer : bool
        Require an integral value (returned as a float; wrap it in ``int``).

    Raises
    ------
    TypeError
        If ``x`` is not a real number (a bool, a string, None, an array).
    ValueError
        If ``x`` is NaN or infinite or violates the sign or integer condition.

    Examples
    --------
    >>> as_real_number(1e-6, "rtol", positive=True)
    1e-06
    >>> as_real_number(0.0, "rtol", positive=True)
    Traceback (most recent call last):
    ...
    ValueError: rtol must be positive, found 0
    >>> as_real_number(True, "tol")
    Traceback (most recent call last):
    ...
    TypeError: tol must be a real number, found bool True
    """
    if isinstance(x, np.ndarray) and x.ndim == 0:
        x = x.item()
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a real number, found {type(x).__name__} {x!r}")
    v = float(x)
    if not np.isfinite(v):
        raise ValueError(f"{name} must be finite, found {v}")
    if positive and not v > 0:
        raise ValueError(f"{name} must be positive, found {v:g}")
    if nonnegative and not v >= 0:
        raise ValueError(f"{name} must be nonnegative, found {v:g}")
    if integer and v != np.floor(v):
        raise ValueError(f"{name} must be an integer, found {v:g}")
    return v


def _real_array(x: Any, name: str, what: str) -> np.ndarray:
    """``np.asarray(x)`` if it holds real numbers (ints or floats); else a TypeError naming ``name``."""
    if x is None or isinstance(x, (str, bytes)):
        raise TypeError(f"{name} must be {what}, found {type(x).__name__} {x!r}")
    raw = np.asarray(x)
    if np.iscomplexobj(raw):
        raise TypeError(f"{name} must be real, found complex entries")
    if raw.dtype.kind not in "iuf":          # bool, str, object (None inside a list), ...
        raise TypeError(f"{name} must be {what}, found entries of type {raw.dtype}")
    return raw


def as_real_vector(x: Any, name: str) -> np.ndarray:
    """Coerce ``x`` (a number or a 1-D sequence) to a non-empty 1-D array of finite real numbers.

    Used for frequency grids ``w`` and gain grids.

    Examples
    --------
    >>> as_real_vector(2.0, "w")
    array([2.])
    >>> as_real_vector([[1.0, 2.0]], "w")
    Traceback (most recent call last):
    ...
    ValueError: w must be a number or a 1-D sequence, found 2 dimensions
    """
    raw = _real_array(x, name, "real numbers")
    if raw.ndim > 1:
        raise ValueError(f"{name} must be a number or a 1-D sequence, found {raw.ndim} dimensions")
    v = np.atleast_1d(raw.astype(float))
    if v.size == 0:
        raise ValueError(f"{name} must hold at least one value, found none")
    if not np.all(np.isfinite(v)):
        bad = int(np.argmax(~np.isfinite(v)))
        raise ValueError(f"{name} must have finite entries, found {v[bad]} at index {bad}")
    return v


def as_matrix(M: Any, name: str, shape: tuple[int | None, int | None] | None = None,
              *, rows_meaning: str | None = None, cols_meaning: str | None = None,
              allow_empty: bool = True) -> np.ndarray:
    """Coerce ``M`` to a finite 2-D float array and check its shape.

    Parameters
    ----------
    M : array_like
        The matrix. Scalars become 1 x 1 and 1-D arrays become a single row.
    name : str
        The argument name used in error messages.
    shape : tuple of (int or None), optional
        Expected ``(rows, cols)``; ``None`` entries are not checked.
    rows_meaning, cols_meaning : str, optional
        What the expected row and column counts stand for, for the message
        (for example ``"the state dimension"``).
    allow_empty : bool
        Whether a dimension of size zero is allowed.

    Returns
    -------
    numpy.ndarray
        A new C-contiguous float64 array.

    Raises
    ------
    TypeError
        If ``M`` is not numeric.
    ValueError
        If ``M`` has NaN or Inf entries, more than two dimensions, or the
        wrong shape.

    Examples
    --------
    >>> as_matrix([[1, 2], [3, 4]], "A", (2, 2)).shape
    (2, 2)
    >>> as_matrix([[1, 2]], "B2", (3, None), rows_meaning="the state dimension")
    Traceback (most recent call last):
    ...
    ValueError: B2 must have 3 rows (the state dimension), found 1
    """
    arr = np.array(_real_array(M, name, "a real numeric matrix"), dtype=float)
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1:
        arr = arr.reshape(1, -1)
    elif arr.ndim > 2:
        raise ValueError(f"{name} must be a 2-D matrix, found {arr.ndim} dimensions")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ValueError(f"{name} must have finite entries, found {arr[tuple(bad)]} at index {tuple(int(i) for i in bad)}")
    if shape is not None:
        r, c = shape
        if r is not None and arr.shape[0] != r:
            extra = f" ({rows_meaning})" if rows_meaning else ""
            raise ValueError(f"{name} must have {r} rows{extra}, found {arr.shape[0]}")
        if c is not None and arr.shape[1] != c:
            extra = f" ({cols_meaning})" if cols_meaning else ""
            raise ValueError(f"{name} must have {c} columns{extra}, found {arr.shape[1]}")
    if not allow_empty and arr.size == 0:
        raise ValueError(f"{name} must not be empty, found shape {arr.shape}")
    return np.ascontiguousarray(arr)


def as_square_matrix(M: Any, name: str, n: int | None = None) -> np.ndarray:
    """Coerce ``M`` to a finite square matrix (of size ``n`` if given).

    Examples
    --------
    >>> as_square_matrix([[1.0, 0.0]], "A")
    Traceback (most recent call last):
    ...
    ValueError: A must be square, found shape (1, 2)
    """
    arr = as_matrix(M, name)
    if arr.shape[0] != arr.shape[1]:
        raise ValueError(f"{name} must be square, found shape {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise ValueError(f"{name} must be {n} x {n}, found {arr.shape[0]} x {arr.shape[1]}")
    return arr


def as_symmetric(M: Any, name: str, n: int | None = None, rtol: float = 1e-10) -> np.ndarray:
    """Coerce ``M`` to a symmetric matrix, checking symmetry relative to its norm.

    The test is ``||M - M'|| <= rtol * max(1, ||M||)`` in the Frobenius norm,
    so a matrix of norm 20 with asymmetry 1e-15 passes. The returned matrix is
    explicitly symmetrised.

    Examples
    --------
    >>> as_symmetric([[2.0, 1.0], [1.0 + 1e-14, 2.0]], "Kp")
    array([[2., 1.],
           [1., 2.]])
    """
    arr = as_square_matrix(M, name, n)
    scale = max(1.0, float(np.linalg.norm(arr)))
    asym = float(np.linalg.norm(arr - arr.T))
    if asym > rtol * scale:
        raise ValueError(f"{name} must be symmetric, found ||{name} - {name}'|| = {asym:.3g} "
                         f"(relative {asym / scale:.3g} > rtol {rtol:g})")
    return symmetrize(arr)


def is_hurwitz(A: np.ndarray, margin: float = 0.0) -> bool:
    """Whether every eigenvalue of ``A`` has real part below ``-margin``.

    Examples
    --------
    >>> import numpy as np
    >>> is_hurwitz(np.diag([-1.0, -2.0])), is_hurwitz(np.diag([-1.0, 0.0]))
    (True, False)
    """
    A = np.asarray(A, dtype=float)
    if A.size == 0:
        return True
    return bool(np.max(np.linalg.eigvals(A).real) < -margin)


@dataclass(frozen=True)
class StateSpaceData:
    """A validated continuous-time realization ``(A, B, C, D)``.

    Attributes
    ----------
    A, B, C, D : numpy.ndarray
        Real finite matrices with consistent shapes (read-only).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    def __post_init__(self) -> None:
        for k in ("A", "B", "C", "D"):
            getattr(self, k).setflags(write=False)

    @property
    def nstates(self) -> int:
        """The state dimension."""
        return self.A.shape[0]

    @property
    def ninputs(self) -> int:
        """The number of inputs."""
        return self.B.shape[1]

    @property
    def noutputs(self) -> int:
        """The number of outputs."""
        return self.C.shape[0]

    def to_control(self):
        """Return the realization as a ``control.StateSpace``."""
        import control

        return control.ss(self.A, self.B, self.C, self.D)

    def freqresp(self, w: np.ndarray) -> np.ndarray:
        """Frequency response ``G(j w)`` as an array of shape (len(w), p, m)."""
        w = np.atleast_1d(np.asarray(w, dtype=float))
        n = self.nstates
        out = np.empty((w.size, self.noutputs, self.ninputs), dtype=complex)
        if n == 0:
            out[:] = self.D
            return out
        # Hessenberg reduction makes each solve O(n^2).
        H, Q = sla.hessenberg(self.A, calc_q=True)
        Bh = Q.T @ self.B
        Ch = self.C @ Q
        eye = np.eye(n)
        for i, wi in enumerate(w):
            out[i] = Ch @ np.linalg.solve(1j * wi * eye - H, Bh) + self.D
        return out


def _from_control(sys: Any, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    import control

    if isinstance(sys, (control.StateSpace, control.TransferFunction)):
        dt = sys.dt
        if dt not in (0, None) and dt is not False:
            raise NotImplementedError(
                f"{name} must be continuous-time (dt = 0), found dt = {dt}; "
                "the discrete-time KYP lemma is not implemented")
    if isinstance(sys, control.TransferFunction):
        for i in range(sys.noutputs):
            for j in range(sys.ninputs):
                num = np.atleast_1d(np.asarray(sys.num[i][j]))
                den = np.atleast_1d(np.asarray(sys.den[i][j]))
                for part, c in (("numerator", num), ("denominator", den)):
                    if np.iscomplexobj(c) or c.dtype.kind not in "iuf":
                        raise TypeError(f"{name}[{i},{j}] {part} must have real coefficients, found {c.dtype}")
                    if not np.all(np.isfinite(c)):
                        raise ValueError(f"{name}[{i},{j}] {part} must have finite coefficients, found {c.tolist()}")
                num = np.trim_zeros(num.astype(float), "f")
                den = np.trim_zeros(den.astype(float), "f")
                if den.size == 0:
                    raise ValueError(f"{name}[{i},{j}] has a zero denominator")
                if num.size > den.size:
                    raise ValueError(
                        f"{name} must be proper, found entry [{i},{j}] with numerator degree "
                        f"{num.size - 1} > denominator degree {den.size - 1}")
        sys = control.tf2ss(sys)
    if isinstance(sys, control.StateSpace):
        return (np.asarray(sys.A, dtype=float), np.asarray(sys.B, dtype=float),
                np.asarray(sys.C, dtype=float), np.asarray(sys.D, dtype=float))
    raise TypeError(f"{name}: unsupported type {type(sys).__name__}")


def as_statespace_data(sys: Any, name: str = "sys", *, square: bool = False) -> StateSpaceData:
    """Coerce ``sys`` into a validated :class:`StateSpaceData`.

    Parameters
    ----------
    sys : control.StateSpace, control.TransferFunction, tuple or StateSpaceData
        ``(A, B, C)`` means ``D = 0``; ``(A, B, C, D)`` is the full realization.
    name : str
        The argument name used in error messages.
    square : bool
        If True, require as many inputs as outputs.

    Raises
    ------
    TypeError, ValueError, NotImplementedError
        For unsupported types, bad entries or shapes, improper transfer
        functions, non-square systems (if ``square``) and discrete time.

    Examples
    --------
    >>> d = as_statespace_data(([[-1.0]], [[1.0]], [[2.0]]))
    >>> d.D
    array([[0.]])
    """
    if isinstance(sys, StateSpaceData):
        A, B, C, D = sys.A, sys.B, sys.C, sys.D
    elif isinstance(sys, (tuple, list)):
        if len(sys) not in (3, 4):
            raise ValueError(f"{name} as a tuple must be (A, B, C) or (A, B, C, D), found length {len(sys)}")
        A, B, C = sys[:3]
        D = sys[3] if len(sys) == 4 else None
    else:
        A, B, C, D = _from_control(sys, name)
    A = as_square_matrix(A, f"{name}.A")
    n = A.shape[0]
    B = as_matrix(B, f"{name}.B", (n, None), rows_meaning="the state dimension")
    C = as_matrix(C, f"{name}.C", (None, n), cols_meaning="the state dimension")
    if B.shape[1] == 0 or C.shape[0] == 0:
        raise ValueError(f"{name} must have at least one input and one output, found {B.shape[1]} and {C.shape[0]}")
    if D is None:
        D = np.zeros((C.shape[0], B.shape[1]))
    D = as_matrix(D, f"{name}.D", (C.shape[0], B.shape[1]),
                  rows_meaning="the number of outputs", cols_meaning="the number of inputs")
    if square and B.shape[1] != C.shape[0]:
        raise ValueError(f"{name} must be square (as many inputs as outputs), found "
                         f"{C.shape[0]} outputs and {B.shape[1]} inputs")
    return StateSpaceData(A, B, C, D)


def as_controller(controller: Any, name: str = "controller") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Coerce a strictly proper controller into ``(Ac, Bc, Cc)``.

    Accepts a tuple ``(Ac, Bc, Cc)``, ``(Ac, Bc, Cc, Dc)`` with ``Dc = 0``, a
    ``control.StateSpace`` or ``TransferFunction`` with zero feedthrough, or
    any object with attributes ``Ac, Bc, Cc`` (such as a ``DesignResult``).
    A zero-order controller (``Ac`` of shape (0, 0)) is allowed.

    Examples
    --------
    >>> Ac, Bc, Cc = as_controller(([[-1.0]], [[1.0]], [[3.0]]))
    >>> Cc
    array([[3.]])
    """
    if all(hasattr(controller, k) for k in ("Ac", "Bc", "Cc")):
        Ac, Bc, Cc = controller.Ac, controller.Bc, controller.Cc
        if getattr(controller, "Dc", None) is not None:
            Dc = as_matrix(controller.Dc, f"{name}.Dc")
            if np.any(Dc != 0):
                raise ValueError(f"{name} must be strictly proper (Dc = 0), found ||Dc|| = {np.linalg.norm(Dc):.3g}")
    elif isinstance(controller, (tuple, list)) and len(controller) in (3, 4):
        Ac, Bc, Cc = controller[:3]
        if len(controller) == 4:
            Dc = as_matrix(controller[3], f"{name}.Dc")
            if np.any(Dc != 0):
                raise ValueError(f"{name} must be strictly proper (Dc = 0), found ||Dc|| = {np.linalg.norm(Dc):.3g}")
    else:
        Ac, Bc, Cc, Dc = _from_control(controller, name)
        if np.any(Dc != 0):
            raise ValueError(f"{name} must be strictly proper (Dc = 0), found ||Dc|| = {np.linalg.norm(Dc):.3g}")
    if Ac is not None and np.size(Ac) == 0:
        Ac = np.zeros((0, 0))
    Ac = as_square_matrix(Ac, f"{name}.Ac")
    nc = Ac.shape[0]
    Bc = as_matrix(Bc, f"{name}.Bc", (nc, None), rows_meaning="the controller order")
    Cc = as_matrix(Cc, f"{name}.Cc", (None, nc), cols_meaning="the controller order")
    return Ac, Bc, Cc
