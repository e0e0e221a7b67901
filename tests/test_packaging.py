"""A real wheel of the working tree (issue 11): it holds the shipped experiments as package data
(``smctl/experiments/``, from the top-level ``experiments/`` folder) and their schemas, and an install
of it alone, away from the repository, lists them and writes a copy that runs.

The wheel is built from a copy of the files a build reads (pyproject.toml, README.md, smctl/,
firmware_model/, experiments/) with the setuptools already installed (no build isolation, no index:
no network), and installed with ``pip install --no-deps --target``; its ``smctl`` then runs with
that directory first on ``sys.path``.
"""

from __future__ import annotations

import os
import pathlib
import shutil
import subprocess
import sys
import zipfile

import pytest
import yaml

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHIPPED = sorted(p.name for p in (ROOT / "experiments").glob("*.yaml"))


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    d = tmp_path_factory.mktemp("wheel")
    src = d / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    junk = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for name in ("smctl", "firmware_model", "experiments"):
        shutil.copytree(ROOT / name, src / name, ignore=junk)
    p = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index",
                        "-q", "-w", str(d / "dist"), str(src)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    (whl,) = (d / "dist").glob("smctl-*.whl")
    return whl


def test_the_wheel_holds_the_experiments_and_their_schemas(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for spec in SHIPPED:
        assert f"smctl/experiments/{spec}" in names, spec
    assert {"smctl/experiments/spec.schema.json", "smctl/experiments/sweep.schema.json",
            "smctl/bus/data/smctl.dbc"} <= names
    assert not [n for n in names if n.startswith(("experiments/", "tests/", "benchmarks/", "docs/"))]
    for spec in SHIPPED:
        assert zipfile.ZipFile(wheel).read(f"smctl/experiments/{spec}") == (ROOT / "experiments" / spec).read_bytes()


def test_an_install_of_the_wheel_alone_lists_and_copies_them(wheel, tmp_path):
    site = tmp_path / "site"
    p = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-index", "-q", "--target",
                        str(site), str(wheel)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    work = tmp_path / "work"  # away from the repository
    work.mkdir()
    env = dict(os.environ, PYTHONPATH=str(site), COLUMNS="200")

    def smctl(*args):
        return subprocess.run([sys.executable, "-m", "smctl", *args], cwd=work, env=env, capture_output=True,
                              text=True, timeout=300)

    where = subprocess.run([sys.executable, "-c", "import smctl; print(smctl.__file__)"], cwd=work, env=env,
                           capture_output=True, text=True)
    assert pathlib.Path(where.stdout.strip()).is_relative_to(site), where.stdout + where.stderr

    listed = smctl("experiments")
    assert listed.returncode == 0, listed.stderr
    for spec in SHIPPED:
        assert pathlib.Path(spec).stem in listed.stdout, spec
    made = smctl("init", "mine")
    assert made.returncode == 0, made.stderr
    first = (work / "mine.yaml").read_text().splitlines()[0]
    schema = pathlib.Path(first.split("$schema=", 1)[1])
    assert schema.is_relative_to(site) and schema.is_file(), first
    data = yaml.safe_load((work / "mine.yaml").read_text())
    data["duration"] = 0.05  # a short run of the copy
    data["metrics"]["late_start"] = 0.04
    data.pop("assertions", None)
    (work / "mine.yaml").write_text(yaml.safe_dump(data))
    ran = smctl("run", "mine.yaml")
    assert ran.returncode == 0, ran.stdout + ran.stderr
    assert list((work / "results" / "mine").glob("*/run.mcap"))
