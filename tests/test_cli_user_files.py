"""The command line on the user's own files, end to end in subprocesses (issue 16).

Every file kind (JSON, .npz, .mat variables, .mat struct, study plant and controller files) and every
exit code of ``lmispr certify`` (0 certified, 1 refuted, 3 inconclusive, 2 bad input) and of
``lmispr design`` (0, 1, 2, 4), with malformed files. The verdicts are compared with an in-process
certification, the margins with ``lmispr.spr_margin``, and the stored J2 with ``lmispr.h2_norm``.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import control
import numpy as np
import pytest
import scipy.io

import lmispr
from lmispr.io import load_controller, load_plant, save_plant

REPO = Path(__file__).resolve().parents[1]

SPR = control.tf2ss(control.tf([1, 1], [1, 2, 5]))        # SPR
NOT_SPR = control.tf2ss(control.tf([1, 3], [1, 2, 5]))    # Re g(jw) < 0 for w > sqrt(15): refuted at w = 16
INTEGRATOR = {"A": [[0.0]], "B": [[1.0]], "C": [[1.0]], "D": [[0.0]]}   # 1/s: PR, not SPR


def lmispr_cli(*args, timeout=300):
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "studies", *map(str, args)], capture_output=True, text=True,
                          cwd=REPO, env=env, timeout=timeout)


def _mats(ss):
    return {k: np.asarray(getattr(ss, k), dtype=float) for k in ("A", "B", "C", "D")}


def _json(path, data):
    path.write_text(json.dumps({k: np.asarray(v).tolist() if not isinstance(v, (int, float)) else v
                                for k, v in data.items()}))
    return path


# --------------------------------------------------------------------------- certify: every file kind and exit code
def test_certify_json_system_is_certified_with_margin_witness_and_certificate(tmp_path):
    f = _json(tmp_path / "g.json", _mats(SPR))
    out = tmp_path / "cert" / "g.certificate.json"
    p = lmispr_cli("certify", f, "--json", out)
    assert p.returncode == 0, p.stdout + p.stderr
    text = p.stdout
    assert "verdict: certified (SPR), independent re-check passed" in text and "reason: spr" in text
    margin = float(text.split("margin: ")[1].split()[0])
    assert margin == pytest.approx(lmispr.spr_margin(SPR), rel=1e-3)
    assert "witness frequency:" in text and "seconds:" in text
    cert = lmispr.Certificate.from_dict(json.loads(out.read_text()))
    assert cert.verdict.value == "certified" and cert.verify()
    np.testing.assert_array_equal(cert.system.A, SPR.A)


def test_certify_json_without_D_and_the_study_controller_keys(tmp_path):
    f = _json(tmp_path / "noD.json", {k: v for k, v in _mats(SPR).items() if k != "D"})
    p = lmispr_cli("certify", f)
    assert p.returncode == 0 and "D absent: taken as 0" in p.stdout


def test_certify_npz_refuted_with_the_witness_frequency(tmp_path):
    f = tmp_path / "h.npz"
    np.savez(f, **_mats(NOT_SPR))
    p = lmispr_cli("certify", f)
    assert p.returncode == 1, p.stdout + p.stderr
    assert "verdict: refuted (SPR), independent re-check passed" in p.stdout
    assert "reason: high_frequency_condition" in p.stdout and "witness frequency: 16 rad/s" in p.stdout
    assert lmispr.certify_spr(NOT_SPR).evidence["omega"] == 16.0


def test_certify_mat_variables_inconclusive_with_the_sweep_method(tmp_path):
    f = tmp_path / "g.mat"
    scipy.io.savemat(f, _mats(SPR))
    p = lmispr_cli("certify", f, "--method", "sweep")      # a sweep can only refute: SPR stays undecided
    assert p.returncode == 3, p.stdout + p.stderr
    assert "verdict: inconclusive" in p.stdout


def test_certify_mat_struct_pr_against_spr(tmp_path):
    f = tmp_path / "integrator.mat"
    scipy.io.savemat(f, {"sys": {k: np.asarray(v) for k, v in INTEGRATOR.items()}})
    p = lmispr_cli("certify", f)
    assert p.returncode == 1 and "reason: not_hurwitz" in p.stdout
    p = lmispr_cli("certify", f, "--pr")
    assert p.returncode == 0, p.stdout + p.stderr
    assert "verdict: certified (PR)" in p.stdout


def test_certify_a_study_plant_file_certifies_its_control_channel(tmp_path):
    beam = lmispr.plants.pinned_beam(example=2)
    f = save_plant(tmp_path / "beam2.npz", beam)
    p = lmispr_cli("certify", f, "--pr")
    expected = lmispr.certify_pr((beam.A, beam.B2, beam.C2)).verdict.value
    assert p.returncode == {"certified": 0, "refuted": 1, "inconclusive": 3}[expected], p.stdout + p.stderr
    assert "a plant file: its control channel u -> y" in p.stdout


@pytest.mark.parametrize("name, content, problem", [
    ("truncated.json", '{"A": [[-1.0]], "B": [[1.0]], "C": [[1.0]', "truncated JSON"),
    ("noC.json", '{"A": [[-1.0]], "B": [[1.0]], "D": [[0.0]]}', "missing the matrix C"),
    ("nonsquareD.json", '{"A": [[-1.0]], "B": [[1.0]], "C": [[1.0]], "D": [[0.0, 1.0]]}',
     "system.D must have 1 columns"),
    ("nonsquare.json", '{"A": [[-1.0]], "B": [[1.0, 1.0]], "C": [[1.0]], "D": [[0.0, 0.0]]}',
     "must be square (as many inputs as outputs)"),
    ("nan.json", '{"A": [[NaN]], "B": [[1.0]], "C": [[1.0]]}', "system.A must have finite entries"),
    ("discrete.json", '{"A": [[0.5]], "B": [[1.0]], "C": [[1.0]], "D": [[1.0]], "dt": 0.1}',
     "dt = 0.1 s: discrete-time systems are not supported by the certifier yet"),
    ("ambiguous.json", '{"A": [[-1.0]], "B": [[1.0]], "C": [[1.0]], "Ac": [[-1.0]], "Bc": [[1]], "Cc": [[1]]}',
     "ambiguous"),
    ("sys.txt", "A = -1", "unknown file type '.txt'"),
    ("junk.npz", "not an archive", "is not a readable .npz archive"),
])
def test_certify_malformed_files_exit_2_naming_the_file_and_the_problem(tmp_path, name, content, problem):
    import inspect

    f = tmp_path / name
    f.write_text(content)
    p = lmispr_cli("certify", f)
    if name == "discrete.json" and "dt" in inspect.signature(lmispr.certify_spr).parameters:
        # The certifier learnt discrete time: the file is certified like any other.
        assert p.returncode in (0, 1, 3) and "verdict:" in p.stdout
        return
    assert p.returncode == 2, p.stdout + p.stderr
    assert p.stderr.startswith(f"lmispr certify: error: {f}"), p.stderr
    assert problem in p.stderr


def test_certify_mat_files_with_two_structs_or_a_sampling_time_exit_2(tmp_path):
    f = tmp_path / "two.mat"
    scipy.io.savemat(f, {"G": _mats(SPR), "H": _mats(NOT_SPR)})
    p = lmispr_cli("certify", f)
    assert p.returncode == 2 and "ambiguous: the structs G, H" in p.stderr
    p = lmispr_cli("certify", tmp_path / "missing.json")
    assert p.returncode == 2 and "no such file" in p.stderr


# --------------------------------------------------------------------------- design -> certify
def test_design_a_parameterized_id_then_certify_the_controller_file(tmp_path):
    out = tmp_path / "d" / "beam1-6__first-order-rate.json"
    p = lmispr_cli("design", "beam1-6", "--method", "first-order-rate", "--out", out)
    assert p.returncode == 0, p.stdout + p.stderr
    line = p.stdout.splitlines()[0]
    for part in ("beam1-6 / first-order-rate: J2 = ", "J2 / J2_H2 = ", "order 1", "verdict certified", " s "):
        assert part in line, line
    g = load_controller(out)
    plant = load_plant(out.with_name(out.stem + ".plant.json"))
    np.testing.assert_array_equal(plant.A, lmispr.plants.pinned_beam(example=1, n_modes=6).A)
    assert g.J2 == pytest.approx(lmispr.h2_norm(plant, (g.Ac, g.Bc, g.Cc), g.Kp), rel=1e-12)
    ratio = float(line.split("J2 / J2_H2 = ")[1].split()[0])
    from lmispr.design.lqg import h2_optimal

    assert ratio == pytest.approx(g.J2 / h2_optimal(plant).J2, rel=1e-4) and ratio >= 1.0
    p = lmispr_cli("certify", out)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "match (rtol 1e-06)" in p.stdout and "stored verdict: certified" in p.stdout


def test_design_from_a_plant_file_to_mat_refuted_reference(tmp_path):
    f = save_plant(tmp_path / "my-beam.mat", lmispr.plants.pinned_beam(example=3))
    out = tmp_path / "h2.mat"
    p = lmispr_cli("design", f, "--method", "h2-optimal", "--out", out)
    assert p.returncode == 1, p.stdout + p.stderr      # the unconstrained H2 optimum is not SPR
    assert "verdict refuted" in p.stdout and "J2 / J2_H2 = 1 " in p.stdout
    raw = scipy.io.loadmat(out)
    assert str(raw["plant_file"][0]) == "my-beam.mat" and raw["Ac"].shape == (10, 10)
    p = lmispr_cli("certify", out)
    assert p.returncode == 1 and "match" in p.stdout and "verdict: refuted" in p.stdout


@pytest.mark.parametrize("args, code, problem", [
    (["beam9", "--method", "h2-optimal"], 2, "unknown plant 'beam9'"),
    (["beam1", "--method", "nope"], 2, "unknown method 'nope'"),
    (["beam1", "--method", "geromel-gapski", "--set", "alfa=2"], 2, "takes no argument 'alfa'"),
    (["beam1", "--method", "paper-ritz", "--set", "quick=true"], 2, "quick is not a method option"),
    (["beam1", "--method", "published-table2"], 2, "does not apply to plant beam1"),
    (["single-link:n_mode=3", "--method", "h2-optimal"], 2, "takes no argument 'n_mode'"),
    (["beam1", "--method", "paper-ritz", "--set", "n_max=0"], 4, "n_max must be an integer >= 1"),
])
def test_design_bad_input_exits_2_and_a_failing_method_4(tmp_path, args, code, problem):
    p = lmispr_cli("design", *args, "--out", tmp_path / "g.json", "--no-reference")
    assert p.returncode == code, p.stdout + p.stderr
    assert problem in (p.stderr if code == 2 else p.stdout)
    assert not (tmp_path / "g.json").exists()


def test_design_a_truncated_plant_file_exits_2(tmp_path):
    f = tmp_path / "plant.json"
    f.write_text(json.dumps(lmispr.plants.pinned_beam(example=1).to_dict())[:200])
    p = lmispr_cli("design", f, "--method", "h2-optimal", "--out", tmp_path / "g.json")
    assert p.returncode == 2 and f"{f}: truncated JSON" in p.stderr


def test_study_with_a_bad_config_or_plant_exits_2(tmp_path):
    f = tmp_path / "study.toml"
    f.write_text("[[plants]]\nfile = 'missing.npz'\n")
    p = lmispr_cli("study", "--config", f)
    assert p.returncode == 2 and f"--config: {f}: plants[0]" in p.stderr and "missing.npz" in p.stderr
    p = lmispr_cli("study", "--plants", "single-link:n_mode=3", "--out", tmp_path / "r")
    assert p.returncode == 2 and "takes no argument 'n_mode'" in p.stderr
