"""The FMUs' sources/: compiled alone, by gcc and by FMPy's CMake build, they give the shipped binary's results."""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from cosim.fmubuild import build as fmubuild

FMUS = Path(__file__).resolve().parents[1] / "fmus"
PLATFORM = {"2.0": "linux64", "3.0": "x86_64-linux"}


def _listed_sources(folder: Path, version: str) -> list[str]:
    """The files to compile, as the FMU itself lists them: FMI 2's SourceFiles, FMI 3's buildDescription.xml."""
    if version == "2.0":
        root = ET.parse(folder / "modelDescription.xml").getroot()
        lists = [[f.get("name") for f in kind.iter("File")] for kind in (root.find("ModelExchange"), root.find("CoSimulation"))]
        assert lists[0] == lists[1]  # one binary for both interfaces
        return lists[0]
    root = ET.parse(folder / "sources" / "buildDescription.xml").getroot()
    assert [lib.get("name") for lib in root.iter("Library")] == ["m"]
    return [f.get("name") for f in root.iter("SourceFile")]


def _unpack_without_binary(fmu: Path, folder: Path) -> None:
    zipfile.ZipFile(fmu).extractall(folder)
    shutil.rmtree(folder / "binaries")


def _experiment(fmu_or_folder) -> np.ndarray:
    """A heating then cooling step of the SMA joint, or a step through the delay: every output."""
    from fmpy import simulate_fmu

    inputs = np.array([(0.0, 0.0), (0.5, 0.4), (1.5, 0.4), (1.6, -0.2)], dtype=[("time", float), ("theta_ref", float)])
    result = simulate_fmu(str(fmu_or_folder), stop_time=2.5, output_interval=0.01, input=inputs, fmi_type="CoSimulation")
    return np.column_stack([result[n] for n in result.dtype.names])


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_the_shipped_sources_compile_alone_with_gcc_and_run_like_the_binary(version, tmp_path):
    fmu = fmubuild.fmu_path(FMUS, "SMAJointStandalone", version)
    _unpack_without_binary(fmu, tmp_path)
    sources = tmp_path / "sources"
    files = _listed_sources(tmp_path, version)
    assert all((sources / f).is_file() for f in files)
    target = tmp_path / "binaries" / PLATFORM[version] / "SMAJointStandalone.so"
    target.parent.mkdir(parents=True)
    # only sources/ on the include path: nothing of the checkout
    run = subprocess.run(["gcc", "-std=c99", "-O2", "-fPIC", "-shared", "-Wall", f"-I{sources}",
                          *[str(sources / f) for f in files], "-o", str(target), "-lm"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert "warning" not in run.stderr, run.stderr
    ours, shipped = _experiment(tmp_path), _experiment(fmu)
    assert ours.shape == shipped.shape and np.ptp(shipped[:, 1]) > 0.1  # the joint moved
    np.testing.assert_allclose(ours, shipped, rtol=1e-12, atol=1e-12)


@pytest.mark.skipif(shutil.which("cmake") is None, reason="FMPy's source build needs cmake")
@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_fmpys_own_source_build_reads_our_build_description(version, tmp_path):
    """An independent importer's reading of SourceFiles / buildDescription.xml (FMPy, CMake)."""
    from fmpy.build import build_platform_binary

    fmu = fmubuild.fmu_path(FMUS, "TransportDelayJoint", version)
    folder = tmp_path / "fmu"
    _unpack_without_binary(fmu, folder)
    build_platform_binary(str(folder.resolve()), build_dir=str(tmp_path))  # CMake wants an absolute folder
    assert (folder / "binaries" / PLATFORM[version] / "TransportDelayJoint.so").is_file()
    ours, shipped = _experiment(folder), _experiment(fmu)
    assert np.ptp(shipped[:, 2]) > 0.5  # theta_delayed followed the step
    np.testing.assert_allclose(ours, shipped, rtol=1e-12, atol=1e-12)
