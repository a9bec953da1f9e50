"""What ``pip install .`` (not editable) installs works on its own: the packages and data files named in
pyproject.toml, run from another directory without the source tree (issue 16).

The installed tree is emulated by copying exactly what setuptools installs for this configuration --
each listed package's modules and the files its ``package-data`` globs match -- so the test needs no
network and no build backend; a module or data file missing from pyproject.toml fails here.
"""

import json
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE_ROOTS = ("lmispr", "baselines", "studies")


def _config():
    return tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]


def test_every_package_and_data_file_is_listed_in_pyproject():
    cfg = _config()
    on_disk = sorted(".".join(p.parent.relative_to(REPO).parts) for root in PACKAGE_ROOTS
                     for p in (REPO / root).rglob("__init__.py") if "__pycache__" not in p.parts)
    assert sorted(cfg["packages"]) == on_disk
    data = cfg["package-data"]
    assert any((REPO / "studies").glob(g) for g in data["studies"])
    for f in (REPO / "studies" / "configs").iterdir():
        assert any(f.match(g) for g in data["studies"]), f"{f} is not installed (package-data)"


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A copy of the installed packages, as setuptools lays them out in site-packages."""
    cfg = _config()
    site = tmp_path_factory.mktemp("site-packages")
    for pkg in cfg["packages"]:
        src = REPO.joinpath(*pkg.split("."))
        dst = site.joinpath(*pkg.split("."))
        dst.mkdir(parents=True, exist_ok=True)
        for f in src.glob("*.py"):
            shutil.copy2(f, dst / f.name)
        for g in cfg.get("package-data", {}).get(pkg, ()):
            for f in src.glob(g):
                (dst / f.relative_to(src)).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(f, dst / f.relative_to(src))
    return site


def _run(installed, cwd, *args):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update(PYTHONPATH=str(installed), MPLBACKEND="Agg")
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=cwd, env=env, timeout=600)


def test_the_installed_package_runs_from_elsewhere(installed, tmp_path):
    p = _run(installed, tmp_path, "-c", "import lmispr, studies, lmispr.testing, lmispr.io, lmispr.simulate; "
             "print(lmispr.__file__); print(studies.__file__)")
    assert p.returncode == 0, p.stderr
    assert all(line.startswith(str(installed)) for line in p.stdout.split())
    # the shipped configurations and their plant file are reachable by name
    p = _run(installed, tmp_path, "-m", "studies", "list")
    assert p.returncode == 0 and "user-plant" in p.stdout and str(installed) in p.stdout, p.stderr
    p = _run(installed, tmp_path, "-c", "from studies.config import load_config; c = load_config('user-plant'); "
             "print(c.registry.plants['my-beam'].build().n)")
    assert p.returncode == 0 and p.stdout.strip() == "8", p.stderr
    # lmispr certify and lmispr design on the user's files
    (tmp_path / "sys.json").write_text(json.dumps({"A": [[-1]], "B": [[1]], "C": [[1]], "D": [[0]]}))
    p = _run(installed, tmp_path, "-m", "studies", "certify", "sys.json")
    assert p.returncode == 0 and "verdict: certified" in p.stdout, p.stdout + p.stderr
    p = _run(installed, tmp_path, "-m", "studies", "design", "beam2", "--method", "h2-optimal", "--out", "g.json")
    assert p.returncode == 1 and "verdict refuted" in p.stdout, p.stdout + p.stderr
    assert (tmp_path / "g.json").is_file() and (tmp_path / "g.plant.json").is_file()
