"""The package is installed under one name, ``upathfinder``, and coexists with universal-pathlib's ``upath``."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from importlib.metadata import distribution, entry_points
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_installed_distribution_has_one_top_level_name():
    dist = distribution("upathfinder")
    assert dist.metadata["Name"] == "upathfinder"
    assert dist.read_text("top_level.txt").split() == ["upathfinder"]


def test_console_scripts_are_upathfinder_only():
    ours = [ep for ep in entry_points(group="console_scripts") if ep.value.startswith("upathfinder.")]
    assert [ep.name for ep in ours] == ["upathfinder"]
    assert not [ep for ep in entry_points(group="console_scripts") if ep.name == "upath"]


@pytest.mark.slow
def test_built_wheel_holds_only_the_upathfinder_package(tmp_path):
    # A real wheel (what PyPI would get), built offline with the venv's setuptools from a copy of the sources
    # (setuptools writes build/ beside pyproject.toml; the checkout stays untouched).
    src = tmp_path / "src_copy"
    shutil.copytree(ROOT / "src", src / "src", ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy(ROOT / name, src / name)
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                        "-w", str(tmp_path), str(src)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    (whl,) = tmp_path.glob("upathfinder-*.whl")
    with zipfile.ZipFile(whl) as z:
        names = z.namelist()
    tops = {n.split("/")[0] for n in names if not n.split("/")[0].endswith((".dist-info", ".data"))}
    assert tops == {"upathfinder"}
    assert any(n.endswith(".safetensors") for n in names), "shipped weights missing from the wheel"
    assert "upathfinder/data/ATTRIBUTION.md" in names


def test_universal_pathlib_and_upathfinder_in_one_process(tmp_path):
    code = ("from upath import UPath; import upathfinder, numpy as np;"
            f"p = UPath({str(tmp_path)!r}) / 'm.map';"
            "upathfinder.write_map(str(p), np.zeros((4, 5), bool));"
            "print(type(p).__module__); print(upathfinder.read_map(str(p)).shape); print(upathfinder.__name__)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    mod, shape, name = r.stdout.split("\n")[:3]
    assert mod.startswith("upath") and shape == "(4, 5)" and name == "upathfinder"
