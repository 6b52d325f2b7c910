"""The built wheel carries the bundled scenarios and the parameter map (importlib.resources).

The wheel is built from a copy of the sources (no build/ appears in the repository), installed
into a fresh venv outside the repository (its dependencies come from this test venv's
site-packages through a ``.pth`` line, so nothing is downloaded for them), and ``quadtune upload
<bundled name> --dry-run --export`` runs there with the default map, from a directory that holds
no quadtune source. About 10 s, most of it building.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest
from helpers.timing import scaled_s

ROOT = Path(__file__).resolve().parents[2]


def _run(*args: str | Path, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(a) for a in args], cwd=cwd, capture_output=True, text=True, timeout=scaled_s(300.0)
    )


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """The ``bin`` directory of a fresh venv with the wheel installed."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    skip = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in ("quadtune", "configs"):
        shutil.copytree(ROOT / name, src / name, ignore=skip)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    built = _run(sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", tmp, src, cwd=tmp)
    assert built.returncode == 0, built.stdout + built.stderr
    wheel = next(tmp.glob("quadtune-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    assert "quadtune/scenarios/px4_params.yaml" in names
    assert "quadtune/scenarios/thesis_circle.yaml" in names
    assert "quadtune/px4/px4_params.json" in names  # PX4's parameter metadata
    # pyproject lists the packages by hand (find cannot see configs/): none may be forgotten
    modules = {str(p.relative_to(ROOT)) for p in (ROOT / "quadtune").rglob("*.py")}
    assert modules - set(names) == set()
    env = tmp / "venv"
    venv.EnvBuilder(with_pip=False).create(env)
    py = env / "bin" / "python"
    site = _run(py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])", cwd=tmp)
    (Path(site.stdout.strip()) / "_test_deps.pth").write_text(sysconfig.get_paths()["purelib"])
    pip = [sys.executable, "-m", "pip", "--python", py, "install", "-q", "--no-deps", "--no-index"]
    inst = _run(*pip, wheel, cwd=tmp)
    assert inst.returncode == 0, inst.stdout + inst.stderr
    return env / "bin"


@pytest.mark.slow
def test_wheel_exports_a_bundled_scenario_with_the_bundled_map(installed, tmp_path) -> None:
    where = _run(
        installed / "python", "-c", "import quadtune; print(quadtune.__file__)", cwd=tmp_path
    )
    assert str(installed.parent) in where.stdout, where.stdout + where.stderr
    out = tmp_path / "thesis.params"
    res = _run(installed / "quadtune", "upload", "thesis_circle", "--dry-run", "--export", out,
               cwd=tmp_path)  # fmt: skip
    assert res.returncode == 0, res.stdout + res.stderr
    rows = [line.split("\t") for line in out.read_text().splitlines() if not line.startswith("#")]
    values = {r[2]: float(r[3]) for r in rows}
    assert values["TRJ_K_F"] == pytest.approx(2.06)  # configs/thesis_circle.yaml gains.k_f
    assert values["TRJ_DIR"] == 1.0  # movement.direction: ccw
    assert "quadtune/scenarios/thesis_circle.yaml" in out.read_text().splitlines()[0]


@pytest.mark.slow
def test_wheel_reads_px4s_parameter_metadata(installed, tmp_path) -> None:
    code = "from quadtune.px4 import param_meta as m; print(m.px4_range('MPC_THR_HOVER'))"
    res = _run(installed / "python", "-c", code, cwd=tmp_path)
    assert res.stdout.strip() == "(0.1, 0.8)", res.stdout + res.stderr
