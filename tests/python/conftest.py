"""Shared fixtures of the Python module's tests: the prix CLI, a small synthetic world, the NAVSIM
fixture (generated as the C++ tests generate it), and scenes.csv readers. Run by ctest
(python_tests) with PYTHONPATH=build/python; by hand:
    PYTHONPATH=build/python python3 -m pytest tests/python
"""
import csv
import json
import math
import os
import subprocess

import pytest

SOURCE_DIR = os.environ.get("PRIX_SOURCE_DIR", os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..")))
BUILD_DIR = os.environ.get("PRIX_BUILD_DIR", os.path.join(SOURCE_DIR, "build"))
PRIX = os.environ.get("PRIX_BINARY", os.path.join(BUILD_DIR, "prix"))
FIXTURE_PYTHON = os.environ.get("PRIX_FIXTURE_PYTHON") or "/usr/bin/python3"
GOLDEN = os.path.join(SOURCE_DIR, "tests", "fixtures", "golden")
NUSCENES = "nuscenes:" + os.path.join(SOURCE_DIR, "tests", "fixtures", "nuscenes-mini") + ",version=v1.0-mini"


def run_cli(*args, check=True):
    r = subprocess.run([PRIX, *map(str, args)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if check and r.returncode != 0:
        raise AssertionError(f"prix {' '.join(map(str, args))} exited {r.returncode}:\n{r.stdout}")
    return r


def cli_eval(out, *args):
    """`prix eval ... --out out` without the HTML report; -> {token: scenes.csv row}."""
    run_cli("eval", *args, "--out", out, "--no-progress", "--no-report", "--worst", "0", "--allow-invalid")
    return csv_rows(os.path.join(out, "scenes.csv"))


def csv_rows(path):
    with open(path, newline="") as f:
        return {r.get("token", r.get("case")): r for r in csv.DictReader(f)}


def cell(v):
    """A number as scenes.csv writes it (%.10g, empty for NaN)."""
    return "" if v is None or (isinstance(v, float) and math.isnan(v)) else "%.10g" % v


def assert_row_equal(got, want, columns, where=""):
    bad = [(c, cell(got[c]), want[c]) for c in columns if cell(got[c]) != want[c]]
    assert not bad, f"{where}: (column, python, cli) {bad}"


@pytest.fixture(scope="session")
def work(tmp_path_factory):
    return tmp_path_factory.mktemp("prix-python")


@pytest.fixture(scope="session")
def world(work):
    """A small synthetic world dataset (splits train / val / test)."""
    d = work / "world"
    run_cli("world", "generate", "--no-progress", "--config", os.path.join(SOURCE_DIR, "configs", "world", "default.yaml"),
            "--scenes", 12, "--seed", 5, "--out", d)
    return str(d)


@pytest.fixture(scope="session")
def navsim_dir():
    """The NAVSIM-format fixture in the build tree (tests/common/navsim_fixture.h makes the same one)."""
    out = os.path.join(BUILD_DIR, "fixtures", "navsim")
    fixtures = os.path.join(SOURCE_DIR, "tests", "fixtures", "navsim")
    os.makedirs(os.path.dirname(out), exist_ok=True)
    cmd = (f"[ -f {out}/.complete ] && [ -z \"$(find {fixtures} -name '*.py' -newer {out}/.complete)\" ] || "
           f"{FIXTURE_PYTHON} {fixtures}/make_navsim_fixture.py --out {out}")
    subprocess.run(["flock", out + ".lock", "sh", "-c", cmd], check=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    return out


@pytest.fixture(scope="session")
def navsim_spec(navsim_dir):
    return f"navsim:{navsim_dir},split=mini,filter={navsim_dir}/filters/all_interval1.yaml"


@pytest.fixture(scope="session")
def weights(work):
    """Fresh prix-tiny weights (seed 0)."""
    p = work / "tiny.safetensors"
    run_cli("weights", "init", "--model", "prix-tiny", "--seed", 0, "--out", p)
    return str(p)


def read_json(path):
    with open(path) as f:
        return json.load(f)
