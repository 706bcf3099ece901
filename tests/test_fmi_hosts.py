"""Issue 4, "Non-Python hosts": a host with no Python in it runs our FMUs
when libpython is preloaded and the interpreter finds numpy
(docs/fmi_hosts.md).

tests/fmi2_c_host.c is compiled here with the system C compiler against the
FMI 2 headers that fmpy ships, and runs each baseline FMU alone from its
declared start values.  Its outputs must be bit-identical to the same call
sequence through fmpy inside this Python process.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
FMUS = ("Chassis", "Aerodynamics", "RearTire", "EngineClutch")
STEP, N_STEPS = 0.005, 40
#: inputs set at initialization where the declared start values leave an FMU idle
#: (Aerodynamics at speed 0 has all outputs 0): a car at ~200 mph
INPUTS = {"Aerodynamics": {"speed": 300.0}}


def libpython() -> Path | None:
    """The shared libpython of this interpreter (what a non-Python host preloads)."""
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return None
    p = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("INSTSONAME")
    return p if p.exists() else None


def host_env(preload: bool = True) -> dict:
    """The environment a non-Python host needs: LD_PRELOAD of libpython,
    PYTHONHOME of the installation, PYTHONPATH to the environment with numpy
    (a venv's site-packages are not on the embedded interpreter's path)."""
    paths = sysconfig.get_paths()
    env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"),
           "PYTHONHOME": sys.base_prefix,
           "PYTHONPATH": os.pathsep.join(dict.fromkeys([paths["purelib"], paths["platlib"]]))}
    if preload:
        env["LD_PRELOAD"] = str(libpython())
    return env


@pytest.fixture(scope="module")
def c_host(tmp_path_factory):
    cc = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if cc is None:
        pytest.skip("no C compiler (cc/gcc/clang) on this machine: the C host cannot be built")
    if libpython() is None:
        pytest.skip("this Python has no shared libpython (built without --enable-shared): "
                    "a non-Python host cannot load the FMUs")
    import fmpy
    headers = Path(fmpy.__file__).parent / "c-code"
    assert (headers / "fmi2Functions.h").exists(), headers
    exe = tmp_path_factory.mktemp("c_host") / "fmi2_c_host"
    subprocess.run([cc, "-O1", "-Wall", "-Werror", f"-I{headers}", "-o", str(exe), str(HERE / "fmi2_c_host.c"), "-ldl"],
                   check=True, capture_output=True, text=True)
    return exe


def _unzip(fmu: Path, dest: Path) -> Path:
    with zipfile.ZipFile(fmu) as z:
        z.extractall(dest)
    return dest


def _outputs(md):
    return [v for v in md.modelVariables if v.causality == "output"]


def _python_host(unzipped: Path, md, inputs):
    """The same calls through fmpy in this process."""
    from fmpy.fmi2 import FMU2Slave

    f = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipped), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="py_host")
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    if inputs:
        f.setReal(list(inputs), list(inputs.values()))
    f.exitInitializationMode()
    vrs = [v.valueReference for v in _outputs(md)]
    rows = []
    for k in range(N_STEPS):
        t = k * STEP
        f.doStep(currentCommunicationPoint=t, communicationStepSize=STEP)
        rows.append([t + STEP] + list(f.getReal(vrs)))
    f.terminate()
    f.freeInstance()
    return rows


@pytest.mark.parametrize("name", FMUS)
def test_c_host_runs_the_fmu_like_fmpy(c_host, fmu_dir, tmp_path, name):
    from fmpy import read_model_description

    fmu = fmu_dir / f"{name}.fmu"
    md = read_model_description(str(fmu))
    d = _unzip(fmu, tmp_path / "c")
    by_name = {v.name: v.valueReference for v in md.modelVariables}
    inputs = {by_name[k]: v for k, v in INPUTS.get(name, {}).items()}
    vrs = [str(v.valueReference) for v in _outputs(md)]
    sets = [f"{k}={v!r}" for k, v in inputs.items()]
    r = subprocess.run([str(c_host), str(d), md.coSimulation.modelIdentifier, md.guid, repr(STEP), str(N_STEPS)]
                       + sets + vrs, env=host_env(), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    c_rows = [[float(x) for x in line.split()] for line in r.stdout.splitlines()]
    py_rows = _python_host(_unzip(fmu, tmp_path / "py"), md, inputs)
    assert len(c_rows) == N_STEPS
    assert any(v != 0.0 for row in c_rows for v in row[1:]), "the FMU stayed idle: nothing compared"
    assert c_rows == py_rows           # bit-identical: %.17g round-trips a double


def test_without_libpython_preloaded_the_fmu_does_not_load(c_host, fmu_dir, tmp_path):
    from fmpy import read_model_description

    fmu = fmu_dir / "RearTire.fmu"
    md = read_model_description(str(fmu))
    d = _unzip(fmu, tmp_path / "c")
    r = subprocess.run([str(c_host), str(d), md.coSimulation.modelIdentifier, md.guid, repr(STEP), "1", "0"],
                       env=host_env(preload=False), capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert "undefined symbol: _Py" in r.stderr, r.stderr
