"""Where Synergy's bundled files are: robot models, demo clips, marker sets.

:func:`bundled` is the one place that turns a bundled folder into a path. It asks the import system for the
package that holds the files (its ``__path__``, as ``importlib.resources`` does), so the same call finds

- the checkout's ``models/`` and ``data/`` under an editable install (``pip install -e .``: setuptools maps the two
  folders into the namespace package ``synergy_assets``, see ``[tool.setuptools.package-dir]`` in pyproject.toml),
- the copies inside ``site-packages/synergy_assets/`` under a wheel (``pip install .``).

When :mod:`pipeline` itself is imported from a source tree (a folder with ``pyproject.toml`` beside
``pipeline/``, e.g. a checkout on ``PYTHONPATH``), that tree's ``models/`` and ``data/`` come first, so the code
and its data always come from the same tree even while another checkout is installed editable.

``importlib.resources.files`` itself is not used for them: on Python 3.11 it fails on a namespace package whose
``__path__`` holds setuptools' editable-finder placeholder (``MultiplexedPath only supports directories``).
Callers get a real :class:`~pathlib.Path` because MuJoCo and Pinocchio open MJCF files (and their includes) by
path; pip always installs wheels unzipped, so there is one.
"""

from __future__ import annotations

from importlib import util
from pathlib import Path

from pipeline.errors import SynergyError

MODELS = "synergy_assets.models"
"""Package of the robot descriptions (one folder per robot with a ``robot.toml``); ``models/`` in the checkout."""
DATA = "synergy_assets.data"
"""Package of the demo clips (``data/`` in the checkout, provenance in its README.md)."""
DEFAULT_ROBOT = "hoap2"
"""The bundled robot (a folder of :data:`MODELS`) a run, a CLI command or an environment uses when none is named: the
only place its name is written in the code."""
MARKERSETS = "plugins.riley"
"""Package holding ``markersets/`` (the Riley retargeter's marker-set TOML files)."""


_SOURCE_FOLDERS = {MODELS: "models", DATA: "data"}
_SOURCE_ROOT = Path(__file__).resolve().parents[1]


def _source_folder(package: str) -> Path | None:
    """The source tree's folder for ``package`` when this code runs from a source tree, else None."""
    name = _SOURCE_FOLDERS.get(package)
    if name is None or not (_SOURCE_ROOT / "pyproject.toml").is_file():
        return None
    folder = _SOURCE_ROOT / name
    return folder if folder.is_dir() else None


class ResourceError(SynergyError):
    """A bundled folder or file is missing: the installation is incomplete."""


def bundled(package: str, *parts: str) -> Path:
    """The path of ``parts`` (a file or folder, e.g. ``"kid", "robot.toml"``) inside the bundled package
    ``package`` (:data:`MODELS`, :data:`DATA`, :data:`MARKERSETS`), or the package folder itself without parts;
    the first folder of the package's ``__path__`` that has it.

    Raises :class:`ResourceError` naming the package and the reinstall command when the package cannot be
    found or the file is not in it.
    """
    fix = "reinstall Synergy (`pip install .`, or `pip install -e .` in a checkout)"
    source = _source_folder(package)
    if source is not None and source.joinpath(*parts).exists():
        return source.joinpath(*parts)
    try:
        spec = util.find_spec(package)
    except ModuleNotFoundError:  # a parent package is missing
        spec = None
    if spec is None or spec.submodule_search_locations is None:
        raise ResourceError(f"the bundled package {package!r} is not installed; {fix}", package=package)
    for location in spec.submodule_search_locations:
        target = Path(location).joinpath(*parts)
        if Path(location).is_dir() and target.exists():
            return target
    wanted = "/".join(parts) or "."
    raise ResourceError(f"{wanted!r} is missing from the bundled package {package!r}; {fix}",
                        package=package, path=wanted)
