"""lmispr.io: systems, plants and controllers in JSON, .npz and .mat files (issue 16)."""

import json

import numpy as np
import pytest
import scipy.io
from numpy.testing import assert_array_equal

import lmispr
from lmispr.io import (FileFormatError, jsonable, load_controller, load_plant, load_system, read_matrices,
                       save_controller, save_plant)

RNG = np.random.default_rng(16)
A = np.array([[-1.0, 2.0], [-3.0, -4.0]])
B = RNG.standard_normal((2, 1))
C = RNG.standard_normal((1, 2))
D = np.array([[0.25]])


def _write(path, data):
    if path.suffix == ".json":
        path.write_text(json.dumps(jsonable(data)))
    elif path.suffix == ".npz":
        np.savez(path, **data)
    else:
        scipy.io.savemat(path, data)
    return path


@pytest.mark.parametrize("suffix", [".json", ".npz", ".mat"])
def test_a_system_reads_back_exactly_in_every_format(tmp_path, suffix):
    f = _write(tmp_path / f"sys{suffix}", {"A": A, "B": B, "C": C, "D": D})
    sf = load_system(f)
    assert sf.kind == "system" and sf.dt == 0.0 and not sf.discrete and sf.notes == ()
    for got, want in zip((sf.system.A, sf.system.B, sf.system.C, sf.system.D), (A, B, C, D)):
        assert_array_equal(got, want)   # JSON floats and MAT doubles round-trip exactly


def test_a_mat_struct_is_one_system_and_two_structs_are_ambiguous(tmp_path):
    f = _write(tmp_path / "s.mat", {"G": {"A": A, "B": B, "C": C, "D": D, "Ts": 0.0}})
    assert_array_equal(load_system(f).system.B, B)
    two = _write(tmp_path / "two.mat", {"G": {"A": A, "B": B, "C": C}, "H": {"A": A, "B": B, "C": C}})
    with pytest.raises(FileFormatError, match=r"two\.mat: ambiguous: the structs G, H"):
        load_system(two)
    both = _write(tmp_path / "both.mat", {"A": A, "B": B, "C": C, "G": {"A": A, "B": B, "C": C}})
    with pytest.raises(FileFormatError, match="top level and in the struct"):
        load_system(both)


def test_missing_D_is_zero_and_dt_is_read(tmp_path):
    sf = load_system(_write(tmp_path / "s.json", {"A": A, "B": B, "C": C, "dt": 0.05}))
    assert_array_equal(sf.system.D, np.zeros((1, 1)))
    assert sf.notes == ("D absent: taken as 0",) and sf.dt == 0.05 and sf.discrete
    sf = load_system(_write(tmp_path / "t.mat", {"A": A, "B": B, "C": C, "Ts": 0.01}))
    assert sf.dt == 0.01


@pytest.mark.parametrize("content, problem", [
    ('{"A": [[-1]], "B": [[1]], "C": [[1]', r"truncated JSON at line 1"),
    ('{"A": [[-1]], "B": [[1]], "C": [[1]] "D": 1}', r"invalid JSON"),
    ('[[-1]]', r"must be an object of named matrices, found a list"),
    ('{"A": [[-1]], "B": [[1]], "D": [[0]]}', r"is a system file missing the matrix C"),
    ('{"A": [[-1]], "B": [[1]], "C": [[1]], "D": [[0, 1]]}', r"system\.D must have 1 columns"),
    ('{"A": [[-1]], "B": [[1, 0]], "C": [[1]], "D": [[0, 0]]}', r"must be square .* 1 outputs and 2 inputs"),
    ('{"A": [[NaN]], "B": [[1]], "C": [[1]]}', r"system\.A must have finite entries, found nan"),
    ('{"A": [[-1, 0]], "B": [[1]], "C": [[1]]}', r"system\.A must be square"),
    ('{"A": [[-1]], "B": [[1]], "C": [[null]]}', r"system\.C must be a real numeric matrix"),
    ('{"A": [[-1]], "B": [[1]], "C": [[1]], "dt": -1}', r"dt must be 0 .* found -1"),
    ('{"A": [[-1]], "B": [[1]], "C": [[1]], "Ac": [[-1]]}', r"ambiguous"),
    ('{"x": 1}', r"holds no system: expected the matrices A, B, C"),
])
def test_malformed_json_names_the_file_and_the_problem(tmp_path, content, problem):
    f = tmp_path / "bad.json"
    f.write_text(content)
    with pytest.raises(FileFormatError, match=problem) as exc:
        load_system(f, square=True)
    assert str(exc.value).startswith(str(f)) and exc.value.path == f


def test_unreadable_files(tmp_path):
    with pytest.raises(FileFormatError, match=r"unknown file type '\.txt'"):
        read_matrices(tmp_path / "sys.txt")
    with pytest.raises(FileNotFoundError):
        read_matrices(tmp_path / "missing.json")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip archive")
    with pytest.raises(FileFormatError, match="not a readable .npz"):
        read_matrices(junk)
    junk = tmp_path / "junk.mat"
    junk.write_bytes(b"\x00" * 200)
    with pytest.raises(FileFormatError, match="junk.mat"):
        read_matrices(junk)


@pytest.mark.parametrize("suffix", [".json", ".npz", ".mat"])
def test_plants_round_trip_and_keep_cp(tmp_path, suffix):
    plant = lmispr.plants.single_link(n_modes=3)
    back = load_plant(save_plant(tmp_path / f"p{suffix}", plant))
    for k in ("A", "B1", "B2", "C1", "D12", "C2", "D21", "Cp"):
        assert_array_equal(getattr(back, k), getattr(plant, k))
    assert back.name == ("single-link" if suffix == ".json" else "p")
    assert lmispr.h2_norm(back, ([[-67.5816]], [[1.0]], [[147.0903]]), 2.1565) == \
        lmispr.h2_norm(plant, ([[-67.5816]], [[1.0]], [[147.0903]]), 2.1565)


def test_a_plant_file_that_violates_the_assumptions_or_lacks_a_block(tmp_path):
    d = lmispr.plants.pinned_beam(example=1).to_dict()
    bad = dict(d, D21=[[1.0, 1.9]])            # D21 B1' != 0
    f = _write(tmp_path / "bad.json", bad)
    with pytest.raises(FileFormatError, match=r"bad\.json: D21 B1' must be 0"):
        load_plant(f)
    f = _write(tmp_path / "nob2.json", {k: v for k, v in d.items() if k != "B2"})
    with pytest.raises(FileFormatError, match="is a plant file missing the matrix B2"):
        load_plant(f)
    with pytest.raises(FileFormatError, match="holds a system, expected plant"):
        load_plant(_write(tmp_path / "sys.json", {"A": A, "B": B, "C": C}))


def test_a_plant_file_certifies_its_control_channel(tmp_path):
    beam = lmispr.plants.pinned_beam(example=1)
    sf = load_system(save_plant(tmp_path / "beam.json", beam))
    assert sf.kind == "plant" and sf.plant.n == 10
    assert_array_equal(sf.system.B, beam.B2)
    assert_array_equal(sf.system.C, beam.C2)


@pytest.mark.parametrize("suffix", [".json", ".mat"])
def test_controllers_round_trip(tmp_path, suffix):
    plant = lmispr.plants.single_link()
    from lmispr.design.result import make_result

    r = make_result("demo", plant, ([[-67.5816]], [[1.0]], [[147.0903]]), 2.1565)
    c = load_controller(save_controller(tmp_path / f"g{suffix}", r, plant_file="plant.json"))
    assert_array_equal(c.Ac, r.Ac)
    assert_array_equal(c.Cc, r.Cc)
    assert_array_equal(c.Kp, r.Kp)
    assert c.J2 == r.J2 and c.record["verdict"] == "certified" and c.record["plant_file"] == "plant.json"
    assert c.plant_path() == ((tmp_path / "plant.json").resolve(), True)
    if suffix == ".mat":
        raw = scipy.io.loadmat(tmp_path / "g.mat")
        assert raw["Ac"].shape == (1, 1) and raw["Kp"].shape == (1, 1) and str(raw["method"][0]) == "demo"


def test_an_unstable_controller_stores_inf_and_a_bad_kp_is_rejected(tmp_path):
    f = save_controller(tmp_path / "u.mat", {"Ac": [[-1.0]], "Bc": [[1.0]], "Cc": [[1.0]], "J2": None})
    assert load_controller(f).J2 == np.inf and load_controller(f).Kp is None
    f = _write(tmp_path / "k.json", {"Ac": [[-1.0]], "Bc": [[1.0]], "Cc": [[1.0]], "Kp": -2.0})
    with pytest.raises(FileFormatError, match=r"k\.json: Kp must be symmetric positive definite"):
        load_controller(f)
    with pytest.raises(FileFormatError, match="written as .json or .mat"):
        save_controller(tmp_path / "g.npz", {"Ac": [[-1.0]], "Bc": [[1.0]], "Cc": [[1.0]]})
