"""``lmispr certify`` and ``lmispr design`` on second-order model files (``M, D, K, B``: .mat, .npz, .json manifest).

* ``lmispr certify model.mat [--pr]``: the energy certificate of
  :mod:`lmispr.certify.structure` (sparse), its independent re-check, and a
  summary. Exit codes as for first-order files (0 certified, 1 refuted, 3
  inconclusive, 2 bad input: the message names the file and the matrix).
* ``lmispr design model.mat --method M --out G.json``: the method on the
  modal design model (``--set n_modes=K``, default 8), the loop certificate
  and the full-model ``J2`` with its error
  (:func:`lmispr.design.fe.design_second_order`); the controller file holds
  ``Ac, Bc, Cc, Kp``, the design-model ``J2``, ``J2_full``, ``J2_full_error``
  and the loop certificate summary.
"""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path
from typing import Any, Mapping, TextIO

__all__ = ["is_second_order_path", "certify_second_order_file", "design_second_order_file"]

#: ``--set`` keys consumed here (the rest go to the design method).
FE_OPTIONS = ("n_modes",)


def is_second_order_path(text: str | os.PathLike[str]) -> bool:
    """True when ``text`` names an existing second-order model file.

    Examples
    --------
    >>> is_second_order_path("beam1")
    False
    """
    from lmispr.plants.second_order import is_second_order_file

    p = Path(text)
    return p.suffix.lower() in (".mat", ".npz", ".json") and is_second_order_file(p)


def certify_second_order_file(path: str | os.PathLike[str], *, strict: bool = True,
                              json_out: str | os.PathLike[str] | None = None, stream: TextIO | None = None) -> int:
    """Certify the model in ``path`` and print a summary; returns the exit code.

    Raises
    ------
    lmispr.io.FileFormatError, ValueError
        Bad input (exit code 2 in the CLI); the message names the file and the matrix.
    """
    import lmispr
    from lmispr.plants.second_order import load_second_order

    from .recheck import exit_code

    stream = stream if stream is not None else sys.stdout
    p = Path(path)
    model = load_second_order(p)
    try:
        cert = lmispr.certify_spr(model) if strict else lmispr.certify_pr(model)
    except ValueError as exc:
        raise ValueError(f"{p}: {exc}") from None
    ok = cert.verify() if cert.verdict.value != "inconclusive" else False
    kind = "SPR" if strict else "PR"
    print(f"{p}: second-order model, N = {model.n_dof} DOF, m = {model.n_inputs}, "
          f"{'collocated' if model.collocated else 'non-collocated'}", file=stream)
    print(f"{kind}: {cert.verdict.value} ({cert.reason}); route {cert.evidence.get('route')}; "
          f"re-check {'passed' if ok else 'not passed'}; {cert.seconds:.3g} s", file=stream)
    if "omega" in cert.evidence:
        print(f"  witness omega = {cert.evidence['omega']:.6g} rad/s, lambda_min = "
              f"{cert.evidence.get('lambda_min', float('nan')):.4g}", file=stream)
    if "explanation" in cert.evidence:
        print(f"  {cert.evidence['explanation']}", file=stream)
    if json_out is not None:
        Path(json_out).write_text(json.dumps(cert.to_dict(), indent=1))
    return exit_code(cert.verdict.value, ok)


def design_second_order_file(path: str | os.PathLike[str], method: str, out: str | os.PathLike[str],
                             options: Mapping[str, Any] | None = None, *, quick: bool = False, seed: int = 0,
                             stream: TextIO | None = None, static_correction: bool | str = "auto") -> int:
    """``lmispr design model.mat --method M``: design on the modal model, verify on the full model.

    Returns the exit code (0 when the controller is certified SPR and the
    loop certified stable, 3 otherwise; 4 when the method failed).
    ``static_correction`` (``--static-correction auto|on|off``) is passed to
    :func:`lmispr.design.fe.design_second_order`; the file records whether it
    was used (``static_correction``) and the design model's DOFs.
    """
    from lmispr.design.fe import design_second_order
    from lmispr.io import jsonable, save_controller
    from lmispr.plants.second_order import load_second_order

    from .one_design import EXIT_METHOD_FAILED, BadDesignInput, method_with_options
    from .registry import REGISTRY

    stream = stream if stream is not None else sys.stdout
    p = Path(path)
    out = Path(out)
    if out.suffix.lower() not in (".json", ".mat"):
        raise BadDesignInput(f"--out {out}: the controller file must end in .json or .mat")
    opts = dict(options or {})
    n_modes = int(opts.pop("n_modes", 8))
    model = load_second_order(p)
    from lmispr.certify.structure import check_definite

    tm = check_definite(model.sparse("M"), "M")
    if tm.holds is False:
        raise BadDesignInput(f"{p}: matrix M must be positive definite: {tm.reason}")
    if not model.collocated:
        raise BadDesignInput(f"{p}: the model is not collocated (Cv = B', Cq = 0): the full-model loop "
                             f"certificate (passivity theorem) needs a collocated rate sensor")
    spec = method_with_options(method, opts)
    fn = spec.resolve()
    kwargs = {**dict(spec.kwargs), "quick": bool(quick), "seed": int(seed)}
    try:
        d = design_second_order(model, lambda plant, **kw: fn(plant, **kw), n_modes=n_modes, options=kwargs,
                                static_correction=static_correction)
    except (ValueError, RuntimeError, ArithmeticError) as exc:
        if type(exc).__name__ == "NotApplicable":
            raise BadDesignInput(f"method {method} does not apply to {p}: {exc}") from None
        print(f"{p} / {method}: the design failed: {type(exc).__name__}: {exc}", file=stream)
        return EXIT_METHOD_FAILED
    r = d.result
    j2 = d.J2_full
    rec = {"method": method, "plant": model.name, "plant_file": os.path.relpath(p.resolve(), out.parent.resolve()),
           "Ac": r.Ac.tolist(), "Bc": r.Bc.tolist(), "Cc": r.Cc.tolist(),
           "Kp": None if r.Kp is None else r.Kp.tolist(), "J2": j2.J2 if j2 is not None else math.inf,
           "J2_design_model": d.J2_design, "J2_full_error": j2.error if j2 is not None else None,
           "n_modes": n_modes, "static_correction": bool(d.design_plant.metadata.get("static_correction", False)),
           "static_correction_reason": d.design_plant.metadata.get("static_correction_reason"),
           "design_dof": int(d.design_plant.n // 2), "order": int(r.order), "verdict": d.verdict,
           "controller_verdict": r.verdict, "loop": jsonable(d.loop.to_dict()), "seconds": dict(d.seconds)}
    written = save_controller(out, rec) if out.suffix.lower() == ".mat" else _write_json(out, rec)
    n_st = d.design_plant.n // 2 - n_modes
    sc_txt = f" + {n_st} static vectors" if d.design_plant.metadata.get("static_correction") else ""
    print(f"{model.name} / {method} on {n_modes} modes{sc_txt}: controller order {r.order}, SPR {r.verdict}; loop "
          f"{d.loop.verdict.value} ({d.loop.reason}); J2 design model {d.J2_design:.6g}, full model "
          + (f"{j2.J2:.6g} +- {j2.error:.2g} ({j2.evaluations} sparse solves)" if j2 is not None else "n/a")
          + f"; {d.seconds['total']:.3g} s", file=stream)
    print(f"wrote {written}", file=stream)
    return 0 if d.verdict == "certified" else 3


def _write_json(out: Path, rec: Mapping[str, Any]) -> Path:
    from lmispr.io import jsonable

    out.write_text(json.dumps(jsonable(dict(rec)), indent=1))
    return out
