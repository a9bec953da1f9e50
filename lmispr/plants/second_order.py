"""Second-order structural models ``M q'' + D q' + K q = B u``, dense or sparse, and their files.

A finite-element code exports a structure as the mass, damping and
stiffness matrices ``M, D, K`` (``N x N``, usually sparse), the actuator
influence matrix ``B`` (``N x m``) and the sensor matrices. The measured
output is ``y = Cq q + Cv q' + Dff u``; the default ``Cv = B'`` with
``Cq = 0`` is the collocated rate sensor (velocity at the actuators), for
which the structure is passive with the energy as its storage function
(:mod:`lmispr.certify.structure`).

Files (:func:`load_second_order`, :func:`save_second_order`):

* ``.mat``: variables ``M, D, K, B`` and optional ``Cq, Cv, Dff`` (sparse or
  dense, as MATLAB's ``save`` writes them);
* ``.npz``: the same names; a sparse matrix is stored as ``<name>_data``,
  ``<name>_indices``, ``<name>_indptr``, ``<name>_shape`` (CSC);
* ``.json`` manifest naming one Matrix Market ``.mtx`` file per matrix,
  relative to the manifest: ``{"format": "second-order", "M": "M.mtx",
  "D": "D.mtx", "K": "K.mtx", "B": "B.mtx", "Cv": ...}``.

Every problem raises :class:`lmispr.io.FileFormatError` (a ``ValueError``)
naming the file and the matrix.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import scipy.sparse as sp

__all__ = ["SecondOrderModel", "load_second_order", "save_second_order", "is_second_order_file",
           "FIRST_ORDER_MAX_BYTES", "SECOND_ORDER_NAMES"]

#: The largest dense first-order realization :meth:`SecondOrderModel.to_first_order` builds (bytes).
FIRST_ORDER_MAX_BYTES = 2 * 1024 ** 3
#: The matrix names of a second-order file.
SECOND_ORDER_NAMES = ("M", "D", "K", "B", "Cq", "Cv", "Dff")

_SYM_RTOL = 1e-10


def _as_operator(X: Any, name: str, shape: tuple[int | None, int | None]) -> np.ndarray | sp.csc_matrix:
    """A finite real dense array or CSC sparse matrix of the given shape, read-only where possible."""
    if sp.issparse(X):
        A = sp.csc_matrix(X, dtype=float if not np.iscomplexobj(X.data) else None)
        if np.iscomplexobj(A.data):
            raise ValueError(f"{name} must be real, found complex entries")
        A = A.astype(float)
        A.sum_duplicates()
        A.eliminate_zeros()
        bad = ~np.isfinite(A.data)
    else:
        try:
            arr = np.asarray(X)
        except Exception as exc:  # noqa: BLE001 - ragged lists and the like
            raise ValueError(f"{name} must be a real matrix, found {type(X).__name__} ({exc})") from None
        if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
            raise ValueError(f"{name} must be a real matrix, found dtype {arr.dtype}")
        if np.iscomplexobj(arr):
            raise ValueError(f"{name} must be real, found complex entries")
        if arr.ndim == 1 and shape[1] == 1:
            arr = arr.reshape(-1, 1)
        if arr.ndim == 0 and shape == (1, 1):
            arr = arr.reshape(1, 1)
        if arr.ndim != 2:
            raise ValueError(f"{name} must be a 2-D matrix, found {arr.ndim} dimension(s)")
        A = np.array(arr, dtype=float)
        bad = ~np.isfinite(A)
    if bad.any():
        raise ValueError(f"{name} must be finite, found {int(bad.sum())} NaN or Inf entr{'y' if bad.sum() == 1 else 'ies'}")
    for axis, want in enumerate(shape):
        if want is not None and A.shape[axis] != want:
            raise ValueError(f"{name} must have shape ({shape[0] if shape[0] is not None else '*'}, "
                             f"{shape[1] if shape[1] is not None else '*'}), found {A.shape}")
    if isinstance(A, np.ndarray):
        A.setflags(write=False)
    return A


def _abs_max(X: Any) -> float:
    if sp.issparse(X):
        return float(abs(X).max()) if X.nnz else 0.0
    return float(np.abs(X).max()) if X.size else 0.0


def _asymmetry(X: Any) -> float:
    """``max |X - X'| / max |X|`` (0 for the zero matrix)."""
    scale = _abs_max(X)
    if scale == 0.0:
        return 0.0
    return _abs_max(X - X.T) / scale


def _check_symmetric(X: Any, name: str, rtol: float) -> None:
    a = _asymmetry(X)
    if not a <= rtol:
        raise ValueError(f"{name} must be symmetric, found max |{name} - {name}'| / max |{name}| = {a:.3g} "
                         f"(tolerance {rtol:.1g})")


def _diag(X: Any) -> np.ndarray:
    return np.asarray(X.diagonal(), dtype=float)


@dataclass(frozen=True, eq=False)
class SecondOrderModel:
    """A validated structural model ``M q'' + D q' + K q = B u``, ``y = Cq q + Cv q' + Dff u``.

    Parameters
    ----------
    M, D, K : array_like or scipy.sparse matrix
        ``N x N`` mass, damping and stiffness. ``M`` and ``K`` must be
        symmetric to the relative tolerance ``sym_rtol`` (``max |X - X'| /
        max |X|``); ``D`` may be nonsymmetric (gyroscopic terms), its
        symmetric part is what dissipates. They are stored as given (dense
        arrays or CSC matrices, symmetrised when within the tolerance).
    B : array_like or sparse
        ``N x m`` actuator influence (force or torque at the actuated DOFs).
    Cq, Cv : array_like or sparse, optional
        ``m x N`` position and rate sensor matrices. Defaults: ``Cv = B'``
        (collocated rate) and ``Cq = 0``.
    Dff : array_like, optional
        ``m x m`` feedthrough (default 0).
    name : str
        A short identifier.
    metadata : dict
        Free-form, JSON-serialisable information (the generators record the
        geometry, the element count, the damping coefficients).
    sym_rtol : float
        Symmetry tolerance of ``M`` and ``K`` (default 1e-10).
    check_definite : bool
        Also check that the diagonal of ``M`` is positive and that the
        diagonals of ``K`` and of the symmetric part of ``D`` are
        nonnegative (default True: necessary conditions, O(nnz)). The
        definiteness tests that need a factorization are in
        :mod:`lmispr.certify.structure.definiteness` and run when the model
        is certified (:func:`lmispr.certify_pr`) or by
        :func:`lmispr.certify.structure.check_definite`.

    Raises
    ------
    ValueError
        Wrong shapes, NaN or Inf entries, asymmetric ``M`` or ``K``, a
        nonpositive mass diagonal; the message names the matrix.

    Examples
    --------
    >>> import numpy as np
    >>> m = SecondOrderModel(M=np.eye(2), D=0.1 * np.eye(2), K=[[2.0, -1.0], [-1.0, 2.0]], B=[[1.0], [0.0]])
    >>> m.n_dof, m.n_inputs, m.collocated
    (2, 1, True)
    >>> m.to_first_order()[0].shape
    (4, 4)
    >>> SecondOrderModel(M=np.eye(2), D=np.zeros((2, 2)), K=[[2.0, -1.0], [0.0, 2.0]], B=[[1.0], [0.0]])
    Traceback (most recent call last):
    ...
    ValueError: K must be symmetric, found max |K - K'| / max |K| = 0.5 (tolerance 1e-10)
    """

    M: Any
    D: Any
    K: Any
    B: Any
    Cq: Any = None
    Cv: Any = None
    Dff: Any = None
    name: str = "structure"
    metadata: Mapping[str, Any] = field(default_factory=dict)
    sym_rtol: float = _SYM_RTOL
    check_definite: bool = True

    def __post_init__(self) -> None:
        if sp.issparse(self.M):
            N = self.M.shape[0]
        else:
            Mt = np.asarray(self.M) if not isinstance(self.M, (int, float)) else np.asarray([[self.M]])
            if Mt.ndim != 2:
                raise ValueError(f"M must be a 2-D square matrix, found {Mt.ndim} dimension(s)")
            N = Mt.shape[0]
        if N == 0:
            raise ValueError("M must have at least one degree of freedom, found shape (0, 0)")
        M = _as_operator(self.M, "M", (N, N))
        D = _as_operator(self.D, "D", (N, N))
        K = _as_operator(self.K, "K", (N, N))
        B = _as_operator(self.B, "B", (N, None))
        m = B.shape[1]
        if m == 0:
            raise ValueError("B must have at least one column (actuator), found 0")
        for X, nm in ((M, "M"), (K, "K")):
            _check_symmetric(X, nm, float(self.sym_rtol))
        M = (M + M.T) * 0.5
        K = (K + K.T) * 0.5
        if isinstance(M, np.ndarray):
            M.setflags(write=False)
            K.setflags(write=False)
        else:
            M, K = sp.csc_matrix(M), sp.csc_matrix(K)
        collocated_default = self.Cv is None and self.Cq is None
        Cv = (B.T.tocsc() if sp.issparse(B) else np.ascontiguousarray(B.T)) if self.Cv is None else \
            _as_operator(self.Cv, "Cv", (m, N))
        Cq = None if self.Cq is None else _as_operator(self.Cq, "Cq", (m, N))
        if isinstance(Cv, np.ndarray):
            Cv.setflags(write=False)
        Dff = np.zeros((m, m)) if self.Dff is None else _as_operator(
            self.Dff.toarray() if sp.issparse(self.Dff) else self.Dff, "Dff", (m, m))
        Dff = np.array(Dff, dtype=float)
        Dff.setflags(write=False)
        if self.check_definite:
            dm, dk = _diag(M), _diag(K)
            if not (dm > 0).all():
                i = int(np.argmin(dm))
                raise ValueError(f"M must be positive definite, found diagonal entry M[{i}, {i}] = {dm[i]:.6g} <= 0")
            if not (dk >= 0).all():
                i = int(np.argmin(dk))
                raise ValueError(f"K must be positive semidefinite, found diagonal entry K[{i}, {i}] = {dk[i]:.6g} < 0")
            dd = _diag(D)
            if not (dd >= 0).all():
                i = int(np.argmin(dd))
                raise ValueError(f"D must be positive semidefinite (dissipative), found diagonal entry "
                                 f"D[{i}, {i}] = {dd[i]:.6g} < 0")
        for k, v in (("M", M), ("D", D), ("K", K), ("B", B), ("Cq", Cq), ("Cv", Cv), ("Dff", Dff)):
            object.__setattr__(self, k, v)
        object.__setattr__(self, "metadata", dict(self.metadata))
        object.__setattr__(self, "_collocated_default", collocated_default)

    # ------------------------------------------------------------------ properties
    @property
    def n_dof(self) -> int:
        """The number of degrees of freedom ``N``."""
        return int(self.M.shape[0])

    @property
    def n_states(self) -> int:
        """``2 N``, the state dimension of the first-order form."""
        return 2 * self.n_dof

    @property
    def n_inputs(self) -> int:
        """The number of actuators ``m``."""
        return int(self.B.shape[1])

    @property
    def is_sparse(self) -> bool:
        """True when ``M`` is stored sparse."""
        return sp.issparse(self.M)

    @property
    def collocated(self) -> bool:
        """True when ``Cq = 0`` and ``Cv = B'`` exactly (entry by entry)."""
        if self.Cq is not None and _abs_max(self.Cq) != 0.0:
            return False
        Bt = self.B.T
        diff = (self.Cv - Bt) if (sp.issparse(self.Cv) or sp.issparse(Bt)) else np.asarray(self.Cv) - np.asarray(Bt)
        return _abs_max(diff) == 0.0

    def nnz(self) -> int:
        """Stored entries of ``M, D, K, B`` (dense: all)."""
        return int(sum(X.nnz if sp.issparse(X) else X.size for X in (self.M, self.D, self.K, self.B)))

    def sparse(self, name: str) -> sp.csc_matrix:
        """Matrix ``name`` as a CSC sparse matrix (``Cq`` None -> the zero matrix)."""
        X = getattr(self, name)
        if X is None:
            X = sp.csc_matrix((self.n_inputs, self.n_dof))
        return sp.csc_matrix(X)

    def dense(self, name: str) -> np.ndarray:
        """Matrix ``name`` as a dense array (``Cq`` None -> zeros)."""
        X = getattr(self, name)
        if X is None:
            return np.zeros((self.n_inputs, self.n_dof))
        return X.toarray() if sp.issparse(X) else np.array(X, dtype=float)

    def first_order_bytes(self) -> int:
        """Bytes of the dense first-order ``(A, B, C, D)`` (the estimate :meth:`to_first_order` checks)."""
        n, m = self.n_states, self.n_inputs
        return 8 * (n * n + 2 * n * m + m * m) + 8 * 3 * self.n_dof ** 2

    def to_first_order(self, max_bytes: int = FIRST_ORDER_MAX_BYTES) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                               np.ndarray]:
        """The dense realization with state ``x = [q; q']``.

        ``A = [[0, I], [-M^-1 K, -M^-1 D]]``, ``B = [0; M^-1 B]``,
        ``C = [Cq, Cv]``, ``D = Dff``.

        Parameters
        ----------
        max_bytes : int
            Refuse (``MemoryError`` with the estimate) when the dense matrices
            would need more (default 2 GiB).

        Examples
        --------
        >>> import numpy as np
        >>> A, B, C, D = SecondOrderModel(M=[[2.0]], D=[[0.2]], K=[[8.0]], B=[[1.0]]).to_first_order()
        >>> A.tolist(), B.ravel().tolist(), C.tolist()
        ([[0.0, 1.0], [-4.0, -0.1]], [0.0, 0.5], [[0.0, 1.0]])
        """
        need = self.first_order_bytes()
        if need > max_bytes:
            raise MemoryError(f"to_first_order: the dense first-order form of {self.name} (N = {self.n_dof} DOF, "
                              f"{self.n_states} states) needs about {need / 1e9:.2f} GB > the limit "
                              f"{max_bytes / 1e9:.2f} GB; use the sparse routes (lmispr.certify_pr on the model, "
                              f"lmispr.plants.modal_model)")
        N, m = self.n_dof, self.n_inputs
        Md = self.dense("M")
        import scipy.linalg as sla
        cf = sla.cho_factor(Md)
        MiK = sla.cho_solve(cf, self.dense("K"))
        MiD = sla.cho_solve(cf, self.dense("D"))
        MiB = sla.cho_solve(cf, self.dense("B"))
        A = np.zeros((2 * N, 2 * N))
        A[:N, N:] = np.eye(N)
        A[N:, :N] = -MiK
        A[N:, N:] = -MiD
        Bf = np.vstack([np.zeros((N, m)), MiB])
        C = np.hstack([self.dense("Cq"), self.dense("Cv")])
        return A, Bf, C, np.array(self.Dff, dtype=float)

    def freqresp(self, omega: float, *, solve: Any = None) -> np.ndarray:
        """``G(j omega) = (Cq + j omega Cv) (K - omega^2 M + j omega D)^-1 B + Dff`` by a sparse solve.

        Examples
        --------
        >>> g = SecondOrderModel(M=[[1.0]], D=[[0.0]], K=[[4.0]], B=[[1.0]]).freqresp(1.0)
        >>> round(complex(g[0, 0]).imag, 12), complex(g[0, 0]).real
        (0.333333333333, 0.0)
        """
        from ..sparse_factor import budgeted_splu

        w = float(omega)
        Z = (self.sparse("K") - (w * w) * self.sparse("M") + (1j * w) * self.sparse("D")).tocsc()
        X = budgeted_splu(Z, f"K - w^2 M + j w D at w = {w:.6g}").solve(self.dense("B").astype(complex))
        return (self.sparse("Cq") @ X + (1j * w) * (self.sparse("Cv") @ X)) + self.Dff

    def with_outputs(self, Cq: Any = None, Cv: Any = None, Dff: Any = None, name: str | None = None
                     ) -> "SecondOrderModel":
        """A copy with other sensor matrices (validated again)."""
        return SecondOrderModel(self.M, self.D, self.K, self.B, Cq=Cq, Cv=Cv, Dff=Dff,
                                name=self.name if name is None else name, metadata=dict(self.metadata),
                                sym_rtol=self.sym_rtol, check_definite=self.check_definite)

    def summary(self) -> dict[str, Any]:
        """Sizes and structure (JSON-able)."""
        return {"name": self.name, "n_dof": self.n_dof, "n_inputs": self.n_inputs, "sparse": self.is_sparse,
                "nnz": self.nnz(), "collocated": self.collocated,
                "Dff_min_eig": float(np.linalg.eigvalsh(0.5 * (self.Dff + self.Dff.T))[0])}

    def __repr__(self) -> str:
        return (f"SecondOrderModel(name={self.name!r}, n_dof={self.n_dof}, n_inputs={self.n_inputs}, "
                f"sparse={self.is_sparse}, collocated={self.collocated})")


# ---------------------------------------------------------------------- files
def _ferr(path: Path, problem: str) -> ValueError:
    from ..io import FileFormatError

    return FileFormatError(path, problem)


def _npz_matrices(path: Path) -> dict[str, Any]:
    import zipfile

    try:
        with np.load(path, allow_pickle=False) as z:
            keys = set(z.files)
            out: dict[str, Any] = {}
            for nm in SECOND_ORDER_NAMES + ("name",):
                if nm in keys:
                    out[nm] = z[nm]
                elif f"{nm}_data" in keys:
                    try:
                        shape = tuple(int(s) for s in z[f"{nm}_shape"])
                        out[nm] = sp.csc_matrix((z[f"{nm}_data"], z[f"{nm}_indices"], z[f"{nm}_indptr"]),
                                                shape=shape)
                    except (KeyError, ValueError, TypeError) as exc:
                        raise _ferr(path, f"matrix {nm}: malformed sparse arrays ({exc})") from None
            return out
    except (OSError, zipfile.BadZipFile, ValueError, EOFError) as exc:
        if type(exc).__name__ == "FileFormatError":
            raise
        raise _ferr(path, f"not a readable .npz file ({exc})") from None


def _mat_matrices(path: Path) -> dict[str, Any]:
    import scipy.io

    try:
        v = scipy.io.loadmat(path, squeeze_me=False)
    except Exception as exc:  # noqa: BLE001 - scipy raises many types for corrupt files
        raise _ferr(path, f"not a readable .mat file ({type(exc).__name__}: {exc})") from None
    v = {k: x for k, x in v.items() if not k.startswith("__")}
    if not any(k in v for k in ("M", "K")):
        structs = [x for x in v.values() if isinstance(x, np.ndarray) and x.dtype.names]
        if len(structs) == 1 and structs[0].size == 1:
            s = structs[0]
            v = {nm: s[nm].flat[0] for nm in s.dtype.names}
    out = {}
    for nm in SECOND_ORDER_NAMES:
        if nm in v:
            x = v[nm]
            out[nm] = x if sp.issparse(x) else np.asarray(x, dtype=float) if np.asarray(x).dtype != object else x
    if "name" in v:
        out["name"] = str(np.asarray(v["name"]).ravel()[0]) if np.asarray(v["name"]).size else None
    return out


def _mtx_matrices(path: Path) -> dict[str, Any]:
    import scipy.io

    try:
        manifest = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise _ferr(path, f"not a readable JSON manifest ({exc})") from None
    if not isinstance(manifest, dict):
        raise _ferr(path, "the manifest must be a JSON object naming one .mtx file per matrix")
    out: dict[str, Any] = {}
    for nm in SECOND_ORDER_NAMES:
        if nm not in manifest or manifest[nm] is None:
            continue
        f = path.parent / str(manifest[nm])
        try:
            out[nm] = scipy.io.mmread(str(f))
        except Exception as exc:  # noqa: BLE001 - corrupt Matrix Market files raise many types
            raise _ferr(path, f"matrix {nm}: cannot read the Matrix Market file {f} "
                              f"({type(exc).__name__}: {exc})") from None
    if "name" in manifest:
        out["name"] = str(manifest["name"])
    if isinstance(manifest.get("metadata"), dict):
        out["metadata"] = manifest["metadata"]
    return out


def is_second_order_file(path: str | os.PathLike[str]) -> bool:
    """True when ``path`` holds a second-order model (the names ``M`` and ``K``; a JSON ``"format":
    "second-order"`` manifest). Never raises on unreadable files (False).

    Examples
    --------
    >>> is_second_order_file("no-such-file.mat")
    False
    """
    p = Path(path)
    if not p.is_file():
        return False
    suf = p.suffix.lower()
    try:
        if suf == ".json":
            d = json.loads(p.read_text())
            return isinstance(d, dict) and d.get("format") == "second-order"
        if suf == ".npz":
            with np.load(p, allow_pickle=False) as z:
                names = set(z.files)
            return ({"M", "K"} <= names or {"M_data", "K_data"} <= names
                    or ("M" in names and "K_data" in names) or ("M_data" in names and "K" in names))
        if suf == ".mat":
            import scipy.io

            names = {n for n, _, _ in scipy.io.whosmat(p)}
            if {"M", "K"} <= names:
                return True
            if len(names) == 1:
                v = scipy.io.loadmat(p)
                s = [x for k, x in v.items() if not k.startswith("__")]
                return bool(s and getattr(s[0], "dtype", None) is not None and s[0].dtype.names
                            and {"M", "K"} <= set(s[0].dtype.names))
    except Exception:  # noqa: BLE001 - a corrupt file is not a second-order file; its loader reports it
        return suf == ".json" and _looks_like_manifest(p)
    return False


def _looks_like_manifest(p: Path) -> bool:
    try:
        return '"second-order"' in p.read_text()[:4096]
    except (OSError, UnicodeDecodeError):
        return False


def load_second_order(path: str | os.PathLike[str], *, name: str | None = None, **kwargs: Any) -> SecondOrderModel:
    """Read a :class:`SecondOrderModel` from a ``.mat``, ``.npz`` or ``.json`` (Matrix Market manifest) file.

    Parameters
    ----------
    path : path
        The file (see the module docstring for the layouts).
    name : str, optional
        The model's name (default: the file's ``name`` entry, else its stem).
    **kwargs
        Passed to :class:`SecondOrderModel` (``sym_rtol``, ``check_definite``).

    Raises
    ------
    lmispr.io.FileFormatError
        A missing, unreadable or corrupt file, a missing matrix, or a matrix
        the model rejects; the message names the file and the matrix.

    Examples
    --------
    >>> import os, tempfile
    >>> from lmispr.plants import fe_beam
    >>> m = fe_beam(n_elements=4)
    >>> with tempfile.TemporaryDirectory() as d:
    ...     f = save_second_order(os.path.join(d, "beam.mat"), m)
    ...     m2 = load_second_order(f)
    >>> m2.n_dof, bool(abs(m2.K - m.K).max() == 0)
    (8, True)
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such file")
    suf = p.suffix.lower()
    if suf == ".mat":
        d = _mat_matrices(p)
    elif suf == ".npz":
        d = _npz_matrices(p)
    elif suf == ".json":
        d = _mtx_matrices(p)
    else:
        raise _ferr(p, f"unknown suffix {suf!r}: a second-order model is read from .mat, .npz or a .json "
                       f"manifest of .mtx files")
    missing = [nm for nm in ("M", "D", "K", "B") if nm not in d]
    if missing:
        raise _ferr(p, f"missing matrix {', '.join(missing)} (a second-order model needs M, D, K, B; "
                       f"found {', '.join(k for k in d if k in SECOND_ORDER_NAMES) or 'none'})")
    nm = name if name is not None else (d.get("name") or p.stem)
    try:
        return SecondOrderModel(d["M"], d["D"], d["K"], d["B"], Cq=d.get("Cq"), Cv=d.get("Cv"), Dff=d.get("Dff"),
                                name=str(nm), metadata={**dict(d.get("metadata") or {}), "source_file": str(p)},
                                **kwargs)
    except ValueError as exc:
        raise _ferr(p, str(exc)) from None


def save_second_order(path: str | os.PathLike[str], model: SecondOrderModel) -> Path:
    """Write ``model`` as ``.mat``, ``.npz`` or a ``.json`` manifest with one ``.mtx`` per matrix.

    Sparse matrices stay sparse. Returns the path written (the manifest for
    ``.json``; the ``.mtx`` files are written next to it as
    ``<stem>.<matrix>.mtx``).

    Examples
    --------
    >>> import os, tempfile
    >>> from lmispr.plants import fe_beam
    >>> with tempfile.TemporaryDirectory() as d:
    ...     f = save_second_order(os.path.join(d, "beam.json"), fe_beam(n_elements=3))
    ...     sorted(os.listdir(d))[:3]
    ['beam.B.mtx', 'beam.Cv.mtx', 'beam.D.mtx']
    """
    p = Path(path)
    suf = p.suffix.lower()
    mats = {nm: getattr(model, nm) for nm in SECOND_ORDER_NAMES if getattr(model, nm) is not None}
    if suf == ".mat":
        import scipy.io

        scipy.io.savemat(p, {k: (sp.csc_matrix(v) if sp.issparse(v) else np.asarray(v)) for k, v in mats.items()}
                         | {"name": model.name}, do_compression=True)
    elif suf == ".npz":
        arrays: dict[str, Any] = {"name": np.array(model.name)}
        for k, v in mats.items():
            if sp.issparse(v):
                c = sp.csc_matrix(v)
                arrays.update({f"{k}_data": c.data, f"{k}_indices": c.indices, f"{k}_indptr": c.indptr,
                               f"{k}_shape": np.array(c.shape)})
            else:
                arrays[k] = np.asarray(v)
        np.savez_compressed(p, **arrays)
    elif suf == ".json":
        import scipy.io

        manifest: dict[str, Any] = {"format": "second-order", "name": model.name}
        for k, v in mats.items():
            f = p.with_name(f"{p.stem}.{k}.mtx")
            scipy.io.mmwrite(str(f), sp.coo_matrix(v) if sp.issparse(v) else np.asarray(v))
            manifest[k] = f.name
        from ..io import jsonable

        manifest["metadata"] = jsonable(dict(model.metadata))
        p.write_text(json.dumps(manifest, indent=1))
    else:
        raise ValueError(f"path must end in .mat, .npz or .json, found {p.suffix!r}")
    return p

