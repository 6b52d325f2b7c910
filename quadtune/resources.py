"""Files that ship inside the package: the bundled scenarios and the PX4 parameter map.

They live in the repository's ``configs/`` directory, the one copy. A wheel installs it as the
package ``quadtune.scenarios`` (``[tool.setuptools.package-dir]`` in pyproject.toml), read through
:mod:`importlib.resources`. setuptools' editable install does not map a renamed subpackage
(``quadtune.scenarios`` is not importable there), so a source checkout reads ``configs/`` beside
the package directly.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

__all__ = ["bundled_dir", "bundled_scenarios", "default_param_map", "scenario_path"]

#: The parameter map's file name among the bundled files.
PARAM_MAP_NAME = "px4_params.yaml"
#: Every bundled parameter map (not scenarios): the default, and the one for a stock PX4.
PARAM_MAP_NAMES = (PARAM_MAP_NAME, "px4_stock_params.yaml")


def bundled_dir() -> Path:
    """The directory of the bundled files (a real directory: quadtune is never zip-imported)."""
    try:  # a namespace package: files() is a MultiplexedPath, its joinpath() a real Path
        anchor = resources.files("quadtune.scenarios").joinpath(PARAM_MAP_NAME)
    except ModuleNotFoundError:  # a source checkout or an editable install
        return Path(__file__).resolve().parents[1] / "configs"
    return Path(str(anchor)).parent


def default_param_map() -> Path:
    """The bundled PX4 parameter map (``configs/px4_params.yaml`` in the repository)."""
    return bundled_dir() / PARAM_MAP_NAME


def bundled_scenarios() -> list[str]:
    """Names of the bundled scenarios (file stems), sorted."""
    return sorted(p.stem for p in bundled_dir().glob("*.yaml") if p.name not in PARAM_MAP_NAMES)


def scenario_path(arg: Path) -> Path:
    """``arg`` when it exists, else the bundled scenario of that name (``thesis_circle`` or
    ``thesis_circle.yaml``), else ``arg`` unchanged (the loader then names the missing file)."""
    if arg.exists() or arg.parent != Path("."):
        return arg
    name = arg.name if arg.suffix in (".yaml", ".yml") else f"{arg.name}.yaml"
    candidate = bundled_dir() / name
    if candidate.stem in bundled_scenarios() and candidate.is_file():
        return candidate
    return arg
