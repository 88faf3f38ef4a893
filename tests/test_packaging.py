"""Packaging hygiene: the licence is a file and an SPDX expression in the metadata."""

from __future__ import annotations

import importlib.metadata
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_licence_is_a_file_and_an_spdx_expression():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["license"] == "MIT" and project["license-files"] == ["LICENSE"]
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")
    assert importlib.metadata.metadata("sma-gait-filter")["License-Expression"] == "MIT"


def test_the_wheel_carries_what_it_needs_and_runs_outside_the_checkout(tmp_path):
    """Build the wheel, install it (not editable) into a fresh virtual environment, and from a
    folder outside the checkout run a shipped scenario by name, copy one out and run the copy, and
    check the bundled FMUs against the bundled Modelica.  (The fresh environment borrows this
    one's dependencies through a .pth file, so the test needs no download of them.)"""
    import os
    import site
    import subprocess
    import sys
    import venv
    import zipfile

    wheels = tmp_path / "wheels"
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "-q", "-w", str(wheels)],
                           capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    wheel = next(wheels.glob("sma_gait_filter-*.whl"))  # the distribution's name
    names = set(zipfile.ZipFile(wheel).namelist())
    for member in ("cosim/bundle/fmus/SMAJointActuator.fmu", "cosim/bundle/fmus/fmi3/SMAJointActuator.fmu",
                   "cosim/bundle/fmus/manifest.json", "cosim/bundle/modelica/SMAActuators.mo",
                   "cosim/bundle/scenarios/paper.yaml", "cosim/data/scenario.schema.json", "cosim/fmubuild/c/core.c"):
        assert member in names, member
    # the master's batched FMU exchange, the implicit coupling's step and the plant's state reader, compiled (gcc is here;
    # without a compiler they are skipped)
    for extension in ("cosim/fmi/_batch", "cosim/plant/_coupling", "cosim/plant/_states"):
        assert any(n.startswith(extension) and n.endswith(".so") for n in names), sorted(names)
    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=True)
    py = env_dir / "bin" / "python"
    target_site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                 capture_output=True, text=True, check=True).stdout.strip()
    Path(target_site, "borrowed_dependencies.pth").write_text(site.getsitepackages()[0] + "\n")
    install = subprocess.run([str(py), "-m", "pip", "install", "--no-deps", "-q", str(wheel)], capture_output=True, text=True)
    assert install.returncode == 0, install.stderr
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    cosim = [str(env_dir / "bin" / "cosim")]

    def run(*args):
        return subprocess.run(cosim + list(map(str, args)), capture_output=True, text=True, cwd=elsewhere, env=env)

    where = subprocess.run([str(py), "-c", "import cosim, cosim.fmi.bundled as b, cosim.fmi.batch as c, "
                            "cosim.plant.coupling as i; print(cosim.__file__, b.FMU_DIR, i._dgesv() is not None, "
                            "c.compiled())"],
                           capture_output=True, text=True, cwd=elsewhere, env=env).stdout
    assert str(env_dir) in where and str(ROOT) not in where, where  # the installed copy, not the checkout
    assert where.split()[-2:] == ["True", "True"], where
    r = run("run", "paper", "--set", "filter.resolution=0.03", "--workers", "2", "--out", "out", "--quiet")
    assert r.returncode == 3, r.stderr  # the too-fast verdict: it ran
    assert len((elsewhere / "out" / "surface.csv").read_text().splitlines()) == 1 + 9
    assert run("scenarios", "copy", "paper_lag", "mine.yaml").returncode == 0
    r = run("pattern", "mine.yaml", "--out", "pattern")
    assert r.returncode == 0 and (elsewhere / "pattern" / "trace.csv").is_file(), r.stderr
    r = run("fmus", "check")
    assert r.returncode == 0 and str(env_dir) in r.stdout, r.stdout + r.stderr
    r = run("run", "paper", "--set", "actuators.hip_r.fmu=fmus/Nowhere.fmu", "--out", "bad")
    assert r.returncode == 2 and "fmus/Nowhere.fmu: no such FMU (tried" in r.stderr
    # the documentation's Python example (docs/usage.md), in the installed package (the filter part on a 3 x 3 grid)
    example = (
        "import cosim\n"
        "s = cosim.load_scenario('flat', {'gait.cycles': 2})\n"
        "plan = cosim.pattern(s)\n"
        "sim = cosim.simulate(s, overrides={'plant.mode': 'ideal'})\n"
        "result = cosim.run_filter('flat', ['filter.resolution=0.03'], workers=2)\n"
        "print(len(plan), sim.summary['status'], result.verdict, len(result.surface))\n")
    r = subprocess.run([str(py), "-c", example], capture_output=True, text=True, cwd=elsewhere, env=env)
    assert r.returncode == 0 and r.stdout.split()[-3:] == ["ok", "too_fast", "4"], r.stdout + r.stderr


def test_pybullets_build_banner_is_silenced(tmp_path):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "cosim", "simulate", "paper", "--mode", "ideal", "--set", "plant.gif=false",
                        "--set", "gait.cycles=1", "--out", str(tmp_path / "sim")], capture_output=True, text=True)
    assert r.returncode in (0, 4), r.stderr
    assert "pybullet build time" not in r.stderr + r.stdout and r.stderr == "", r.stderr
