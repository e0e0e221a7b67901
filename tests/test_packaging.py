"""A real wheel of the working tree (issue 11): it holds the shipped experiments as package data
(``smctl/experiments/``, from the top-level ``experiments/`` folder) and their schemas, and an install
of it alone, away from the repository, lists them and writes a copy that runs.

The wheel is built from a copy of the files a build reads (pyproject.toml, README.md, smctl/,
firmware_model/, experiments/) with the setuptools already installed (no build isolation, no index:
no network; where that setuptools has no bdist_wheel, the same files from its build_py and egg_info,
zipped in the wheel layout), and installed with ``pip install --no-deps --target``; its ``smctl``
then runs with that directory first on ``sys.path``.
"""

from __future__ import annotations

import base64
import hashlib
import importlib.util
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


def _bdist_wheel() -> bool:
    """Whether the installed setuptools can build a wheel (its own bdist_wheel from 70.1 on, else the
    ``wheel`` package's)."""
    try:
        import setuptools.command.bdist_wheel  # noqa: F401
        return True
    except ImportError:
        return importlib.util.find_spec("wheel") is not None


def _wheel_by_hand(src: pathlib.Path, dist: pathlib.Path) -> pathlib.Path:
    """Without bdist_wheel (setuptools < 70.1 and no ``wheel`` package, as on a machine set up by the
    README alone): the wheel from what bdist_wheel puts in one, setuptools' own build_py (the packages
    and their package data, by pyproject's configuration) and egg_info (metadata, entry points), laid
    out and zipped as the wheel format (PEP 427) has them, with its WHEEL and RECORD files."""
    lib, meta = dist.parent / "lib", dist.parent / "meta"
    meta.mkdir()
    setup = [sys.executable, "-c", "from setuptools import setup; setup()", "-q"]
    for args in (["build_py", "--build-lib", str(lib)], ["egg_info", "--egg-base", str(meta)]):
        p = subprocess.run(setup + args, cwd=src, capture_output=True, text=True, timeout=300)
        assert p.returncode == 0, p.stdout + p.stderr
    (egg,) = meta.glob("*.egg-info")
    pkg = (egg / "PKG-INFO").read_text()
    fields = dict(line.split(": ", 1) for line in pkg.splitlines() if ": " in line and not line.startswith(" "))
    info = lib / f"{fields['Name']}-{fields['Version']}.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(pkg)
    for name in ("entry_points.txt", "top_level.txt"):
        shutil.copy(egg / name, info / name)
    (info / "WHEEL").write_text("Wheel-Version: 1.0\nGenerator: tests/test_packaging.py\nRoot-Is-Purelib: true\n"
                                "Tag: py3-none-any\n")
    files = sorted(f for f in lib.rglob("*") if f.is_file())
    record = [f"{f.relative_to(lib).as_posix()},sha256="
              + base64.urlsafe_b64encode(hashlib.sha256(f.read_bytes()).digest()).decode().rstrip("=")
              + f",{f.stat().st_size}" for f in files]
    (info / "RECORD").write_text("\n".join(record + [f"{info.name}/RECORD,,"]) + "\n")
    dist.mkdir()
    whl = dist / f"{info.name.removesuffix('.dist-info')}-py3-none-any.whl"
    with zipfile.ZipFile(whl, "w", zipfile.ZIP_DEFLATED) as z:
        for f in sorted(f for f in lib.rglob("*") if f.is_file()):
            z.write(f, f.relative_to(lib).as_posix())
    return whl


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    d = tmp_path_factory.mktemp("wheel")
    src = d / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    junk = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for name in ("smctl", "firmware_model", "experiments"):
        shutil.copytree(ROOT / name, src / name, ignore=junk)  # (smctl/experiments, a link, as a folder)
    if not _bdist_wheel():
        return _wheel_by_hand(src, d / "dist")
    p = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index",
                        "-q", "-w", str(d / "dist"), str(src)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    (whl,) = (d / "dist").glob("smctl-*.whl")
    return whl


@pytest.mark.slow  # (builds a wheel: a few seconds)
def test_the_wheel_holds_the_experiments_and_their_schemas(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for spec in SHIPPED:
        assert f"smctl/experiments/{spec}" in names, spec
    assert {"smctl/experiments/spec.schema.json", "smctl/experiments/sweep.schema.json",
            "smctl/bus/data/smctl.dbc"} <= names
    assert not [n for n in names if n.startswith(("experiments/", "tests/", "benchmarks/", "docs/"))]
    for spec in SHIPPED:
        assert zipfile.ZipFile(wheel).read(f"smctl/experiments/{spec}") == (ROOT / "experiments" / spec).read_bytes()


@pytest.mark.slow  # (builds and installs a wheel, runs smctl three times)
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
