"""The static correction of the modal design model and the split route for the full-model J2 (issue 23)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lmispr.design.fe import (
    STATIC_AUTO_FRACTION,
    _design_plant,
    dense_reference_h2,
    design_second_order,
    split_h2,
    static_correction_rule,
)
from lmispr.design.result import make_result
from lmispr.plants import fe_beam, fe_truss, save_second_order
from lmispr.plants.structure_plant import modal_model, static_augmented_model


def _response(plant, w):
    """Collocated displacement ``B' q`` per unit force, from the generalized plant."""
    m = plant.m
    n = plant.n
    return plant.C1[:m] @ np.linalg.solve(1j * w * np.eye(n) - plant.A, plant.B2)


@pytest.mark.parametrize("model", [fe_beam(40), fe_truss(4)], ids=["beam", "truss"])
def test_static_correction_is_exact_at_dc_where_the_plain_modes_are_not(model):
    k = 3
    K, M, D, B = (model.dense(x) for x in ("K", "M", "D", "B"))
    exact = B.T @ np.linalg.solve(K, B)                          # the full model's static compliance
    rnd = np.linalg.cond(K) * np.finfo(float).eps
    plain, corr = _design_plant(model, None, k, False), _design_plant(model, None, k, True)
    assert corr.n == 2 * (k + model.n_inputs) and plain.n == 2 * k
    e_plain = np.linalg.norm(_response(plain, 0.0) - exact) / np.linalg.norm(exact)
    e_corr = np.linalg.norm(_response(corr, 0.0) - exact) / np.linalg.norm(exact)
    assert e_corr <= 100 * rnd and e_plain > 1e-4 and e_plain > 1e3 * e_corr, (e_plain, e_corr)
    w = 0.3 * modal_model(model, 1).frequencies[0]               # and below the first mode
    full = B.T @ np.linalg.solve(K - w * w * M + 1j * w * D, B)
    assert np.linalg.norm(_response(corr, w) - full) < 1e-3 * np.linalg.norm(_response(plain, w) - full)
    # the paper's generalized plant form, collocated rate sensor
    assert np.allclose(corr.D12.T @ corr.C1, 0) and np.allclose(corr.D21 @ corr.B1.T, 0)
    assert np.allclose(corr.C2, np.hstack([np.zeros_like(corr.B2.T[:, : k + model.n_inputs]),
                                           corr.B2.T[:, k + model.n_inputs:]]))
    # the fraction is the plain model's relative DC error of the compliance (2-norm)
    a = static_augmented_model(model, k)
    e2 = np.linalg.norm(_response(plain, 0.0) - exact, 2) / np.linalg.norm(exact, 2)
    assert abs(a.static_fraction - e2) <= 1e-6 * e2 + 100 * rnd


def test_static_correction_rule_and_design_with_a_fixed_controller():
    m = fe_beam(60)
    use, frac, why = static_correction_rule(m, 1)                  # one mode misses 3 % of the tip compliance
    assert use and frac > STATIC_AUTO_FRACTION and ">" in why
    use8, frac8, _ = static_correction_rule(m, 8)
    assert not use8 and frac8 < STATIC_AUTO_FRACTION

    def fixed(plant, **kw):
        return make_result("fixed", plant, ([[-5.0]], [[1.0]], [[5.0]]), None)

    for sc, dof in (("auto", 2), (True, 2), (False, 1)):
        d = design_second_order(m, fixed, n_modes=1, static_correction=sc)
        assert d.verdict == "certified" and d.summary()["design_dof"] == dof
        assert d.summary()["static_correction"] is (dof == 2)
        ref = dense_reference_h2(m, ([[-5.0]], [[1.0]], [[5.0]]))
        assert abs(d.J2_full.J2 - ref) <= max(d.J2_full.error, 1e-9 * ref)   # the loop is on the full model
    with pytest.raises(ValueError, match="static_correction"):
        design_second_order(m, fixed, n_modes=1, static_correction="yes")
    from lmispr.plants import SecondOrderModel
    from lmispr.plants.structure_plant import ModalModel

    free = SecondOrderModel(np.eye(3), 0.1 * np.eye(3), [[1, -1, 0], [-1, 2, -1], [0, -1, 1]], np.ones((3, 1)))
    rigid = ModalModel(free, np.array([0.0]), np.ones((3, 1)) / np.sqrt(3), None, 0.0, 0.0)
    with pytest.raises(ValueError, match="singular"):
        static_augmented_model(free, 1, modal=rigid)


def _random_spr(rng, m, n):
    """A random SPR controller (A Hurwitz with A + A' < 0, C = B')."""
    X = rng.standard_normal((n, n))
    A = -(X @ X.T + 0.5 * np.eye(n)) + (X - X.T)
    B = rng.standard_normal((n, m))
    return A, B, B.T.copy()


@pytest.mark.parametrize("seed", [0, 1])
def test_split_h2_against_dense(seed):
    rng = np.random.default_rng(seed)
    for model in (fe_beam(60), fe_truss(3)):
        G = _random_spr(rng, model.n_inputs, 2)
        d = dense_reference_h2(model, G)
        r = split_h2(model, G, k=8)
        assert r.method == "split" and abs(r.J2 - d) <= r.error, (model.name, r.J2, d, r.error)
        assert r.error < 1e-3 * d
        assert abs(r.sequence[0][1] - d) > abs(r.J2 - d)          # the remainder does something


def test_cli_static_correction_round_trip(tmp_path, capsys):
    from studies.cli import build_parser, main

    assert build_parser().parse_args(["design", "x.mat", "--method", "m", "--out", "g.json",
                                      "--static-correction", "on"]).static_correction == "on"
    f = save_second_order(tmp_path / "beam.mat", fe_beam(60))
    recs = {}
    for opt in ("on", "off", "auto"):
        out = tmp_path / f"g_{opt}.json"
        code = main(["design", str(f), "--method", "convex-ritz-approx", "--quick", "--set", "n_modes=2",
                     "--static-correction", opt, "--out", str(out)])
        assert code == 0, capsys.readouterr()
        recs[opt] = json.loads(out.read_text())
    assert recs["on"]["static_correction"] is True and recs["on"]["design_dof"] == 3
    assert recs["off"]["static_correction"] is False and recs["off"]["design_dof"] == 2
    frac = static_correction_rule(fe_beam(60), 2)[1]
    assert recs["auto"]["static_correction"] is (frac > STATIC_AUTO_FRACTION)
    for r in recs.values():
        assert r["verdict"] == "certified" and r["loop"]["verdict"] == "certified"
    assert "static vectors" in capsys.readouterr().out
    assert main(["design", "beam1", "--method", "convex-ritz-approx", "--static-correction", "on",
                 "--out", str(tmp_path / "x.json")]) == 2
    assert "second-order model files" in capsys.readouterr().err


def test_full_model_h2_split_method_matches_split_h2():
    from lmispr.design.fe import full_model_h2

    m = fe_beam(40)
    G = ([[-5.0]], [[1.0]], [[5.0]])
    a = full_model_h2(m, G, method="split", split_options={"k": 6})
    b = split_h2(m, G, k=6)
    assert a.method == "split" and a.J2 == b.J2 and a.error == b.error
    with pytest.raises(ValueError, match="k must be"):
        split_h2(m, G, k=0)
