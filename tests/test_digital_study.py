"""The study's digital step (studies.digital): columns, consistency with the library, the index theorem."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

import lmispr
from lmispr import discretize
from lmispr.certify.indices import input_feedforward_index, output_feedback_index
from lmispr.simulate.sampled import sampled_h2
from studies.digital import (INDEX_COLUMNS, SAMPLED_COLUMNS, damp_every_mode, loop_theorem, modal_damping,
                             plant_channel, run_digital)

REC_SL = {"Ac": [[-67.5816]], "Bc": [[1.0]], "Cc": [[147.0903]], "Kp": 2.1565, "order": 1, "verdict": "certified",
          "J2": 2.96196}
REC_B1 = {"Ac": [[-2.0]], "Bc": [[1.0]], "Cc": [[3.0]], "Kp": None, "order": 1, "verdict": "certified", "J2": None}


@pytest.fixture(scope="module")
def frames(tmp_path_factory):
    out = tmp_path_factory.mktemp("digital")
    plants = {"single-link": lmispr.plants.single_link(), "beam1": lmispr.plants.pinned_beam(example=1)}
    fr = run_digital([("single-link", "fo", REC_SL), ("beam1", "fo", REC_B1)], plants, out, quick=True)
    return fr, out, plants


def test_files_and_columns(frames):
    fr, out, _ = frames
    s, i = pd.read_csv(out / "sampled.csv"), pd.read_csv(out / "indices.csv")
    assert list(s.columns) == list(SAMPLED_COLUMNS) and list(i.columns) == list(INDEX_COLUMNS)
    assert len(s) == len(i) == 2 and set(fr) == {"sampled", "indices"}


def test_sampled_columns_agree_with_the_library(frames):
    fr, _, plants = frames
    row = fr["sampled"].set_index("plant").loc["single-link"]
    g = (np.array(REC_SL["Ac"]), np.array(REC_SL["Bc"]), np.array(REC_SL["Cc"]))
    d = discretize(g, 1e-3)
    assert row["spr_1kHz"] == "certified" and d.is_spr and d.certificate.verify()
    np.testing.assert_allclose(row["J2_sd_1kHz"], sampled_h2(plants["single-link"], d, REC_SL["Kp"]).J2, rtol=1e-12)
    below = sampled_h2(plants["single-link"], discretize(g, row["dt_max_stable"]), REC_SL["Kp"])
    above = sampled_h2(plants["single-link"], discretize(g, row["dt_max_stable"] * 1.1), REC_SL["Kp"])
    assert below.stable and not above.stable


def test_index_theorem_on_a_lossless_plant_needs_a_feedthrough(frames):
    """Single link: the prewrapped channel is lossless PR (nu = rho = 0); a strictly proper SPR
    controller has nu_c = 0, so nu_c + rho_p = 0 and the theorem does not prove the loop; the same
    controller with a feedthrough (nu_c > 0, still rho_c > 0) does."""
    fr, _, plants = frames
    row = fr["indices"].set_index("plant").loc["single-link"]
    assert row["nu_plant"] == 0.0 and row["rho_plant"] == 0.0 and row["nu_controller"] == 0.0
    assert row["rho_controller"] > 0 and row["theorem"] == "not proved" and row["verified"]
    g = (np.array(REC_SL["Ac"]), np.array(REC_SL["Bc"]), np.array(REC_SL["Cc"]), 0.05 * np.eye(1))
    nu_c, rho_c = input_feedforward_index(g), output_feedback_index(g)
    assert nu_c.value > 0.04 and rho_c.value > 0
    assert loop_theorem(row["nu_plant"], row["rho_plant"], nu_c.value, rho_c.value) == "proved"


def test_damped_collocated_beam_is_output_strictly_passive(frames):
    """Beam 1 (damped, collocated): rho_plant > 0, so a strictly proper SPR controller satisfies both sums."""
    fr, _, _ = frames
    row = fr["indices"].set_index("plant").loc["beam1"]
    assert row["rho_plant"] > 0 and row["rho_controller"] > 0 and row["theorem"] == "proved"


def test_two_link_channel_cb_is_not_symmetric_at_mu_08():
    """At mu = 0.8 the first Markov parameter of u -> rho_mu' is not symmetric, so no rho works at high frequency."""
    from lmispr.plants.two_link import THETA_B, TwoLinkArm

    arm = TwoLinkArm()
    base = arm.linearize(THETA_B, mu=0.8)
    G = damp_every_mode(plant_channel(base, 5.0), 0.02)
    CB = G[2] @ G[1]
    asym = np.linalg.norm(CB - CB.T, 2) / np.linalg.norm(CB, 2)
    assert asym > 1e-3
    # the high-frequency Hermitian part is indefinite of order 1/w, G^H G of order 1/w^2
    w = 1e6
    Gw = G[2] @ np.linalg.solve(1j * w * np.eye(G[0].shape[0]) - G[0], G[1])
    lam = np.linalg.eigvalsh(Gw + Gw.conj().T)
    assert lam[0] < 0 < lam[-1] and abs(lam[0]) * w > 0.5 * np.linalg.norm(CB - CB.T, 2)
    rho = output_feedback_index(G, rtol=1e-4)
    assert rho.value == -math.inf and rho.refutation is not None and rho.refutation.verify()
    lam_f = np.linalg.eigvals(modal_damping(base, arm, 0.01, THETA_B).A)
    assert np.sum(lam_f.real < -1e-6) == 8                     # the four flexible modes are damped


def test_sampled_tracking_table(tmp_path):
    from studies.digital import run_sampled_tracking

    rec = {"Ac": (-50.0 * np.eye(2)).tolist(), "Bc": np.eye(2).tolist(), "Cc": (500.0 * np.eye(2)).tolist(),
           "Kp": 40.0, "order": 2}
    df = run_sampled_tracking([("fo", rec)], tmp_path, rates=(1000, 200), t_final=0.3)
    assert (tmp_path / "nonlinear_sampled.csv").is_file()
    assert df["rate_Hz"].tolist() == [1000, 200] and set(df["discrete_verdict"]) == {"certified"}
    assert df.loc[0, "status"] == "completed" and df.loc[0, "max_tip_error"] < 0.05


def test_a_failing_design_gets_an_error_row_and_the_report_names_it(tmp_path):
    """A design whose analysis raises is not silently empty: its rows carry the error, the report lists it."""
    from studies.digital import _report_section

    bad = dict(REC_B1, order=2)                     # 1 x 1 matrices recorded as order 2: reshape fails
    plants = {"beam1": lmispr.plants.pinned_beam(example=1)}
    fr = run_digital([("beam1", "fo", REC_B1), ("beam1", "broken", bad)], plants, tmp_path, quick=True)
    s = fr["sampled"].set_index("method")
    assert s.loc["fo", "error"] in ("", None) or pd.isna(s.loc["fo", "error"])
    assert "ValueError" in s.loc["broken", "error"] and pd.isna(s.loc["broken", "dt_max_stable"])
    assert "ValueError" in fr["indices"].set_index("method").loc["broken", "error"]
    text = _report_section(fr, 1.0)
    assert "failed for 1 of 2 designs" in text and "beam1 / broken: ValueError" in text
    assert pd.read_csv(tmp_path / "sampled.csv")["error"].notna().sum() == 1
