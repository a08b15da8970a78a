"""Synergy works as a wheel: built from a copy of the sources, installed into a fresh virtual environment (with the
CPG plugin's wheel), it finds its bundled robots, clips and marker sets inside that environment and runs a stage
from an empty folder outside the checkout with the same result as the checkout.

The venv sees this interpreter's packages (``--system-site-packages``: no network needed), including the editable
install of the checkout; the tests therefore check that every module and bundled file it uses comes from the venv.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
CLIP = "cmu_basketball_dribble_shoot.c3d"
SOURCES = ("pyproject.toml", "setup.py", "README.md", "pipeline", "plugins", "synergy_gym", "synergy_gym.pth",
           "benchmarks", "models", "data")
CPG_SOURCES = ("pyproject.toml", "README.md", "src")
IGNORE = shutil.ignore_patterns("__pycache__", "*.egg-info", "cpg_biped", "build")


@dataclass(frozen=True)
class Venv:
    root: Path
    python: Path
    synergy: Path
    wheel: Path
    env: dict[str, str]

    def run(self, *args: str | Path, cwd: Path) -> subprocess.CompletedProcess[str]:
        proc = subprocess.run([str(a) for a in args], cwd=cwd, env=self.env, capture_output=True, text=True,
                              check=False)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        return proc


def _copy(names: tuple[str, ...], source: Path, target: Path) -> Path:
    target.mkdir(parents=True)
    for name in names:
        if (source / name).is_dir():
            shutil.copytree(source / name, target / name, ignore=IGNORE)
        else:
            shutil.copy2(source / name, target / name)
    return target


def _build_wheel(source: Path, out: Path) -> Path:
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation",
                           "--wheel-dir", str(out), str(source)], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    (wheel,) = out.glob(f"{source.name}-*.whl")
    return wheel


@pytest.fixture(scope="module")
def venv(tmp_path_factory: pytest.TempPathFactory) -> Venv:
    tmp = tmp_path_factory.mktemp("wheel")
    # build from copies, so the checkout gets no build/ or egg-info and the wheel holds only what the copy has
    wheel = _build_wheel(_copy(SOURCES, REPO, tmp / "synergy"), tmp / "dist")
    cpg_wheel = _build_wheel(_copy(CPG_SOURCES, REPO / "plugins" / "cpg_biped", tmp / "synergy_cpg_biped"),
                             tmp / "dist")
    root = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", "--without-pip", str(root)], check=True)
    python = root / "bin" / "python"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "SYNERGY_MODEL_PATH", "VIRTUAL_ENV")}
    env["SYNERGY_NO_PROGRESS"] = "1"
    subprocess.run([str(python), "-m", "pip", "install", "--quiet", "--no-deps", "--no-index", "--force-reinstall",
                    str(wheel), str(cpg_wheel)], check=True, capture_output=True, env=env)
    return Venv(root, python, root / "bin" / "synergy", wheel, env)


def _expected_wheel_files() -> set[str]:
    """Every code file of the checkout's packages and every bundled file, as the wheel should name them."""
    expected = {"synergy_gym.pth"}  # at the top: site-packages runs its line at interpreter start
    for package in ("pipeline", "plugins", "synergy_gym"):
        for path in (REPO / package).rglob("*.py"):
            rel = path.relative_to(REPO)
            if "__pycache__" not in rel.parts and rel.parts[:2] != ("plugins", "cpg_biped"):
                expected.add(rel.as_posix())
    expected.update(p.relative_to(REPO).as_posix() for p in (REPO / "plugins" / "riley" / "markersets").glob("*"))
    for folder in ("models", "data"):
        for path in (REPO / folder).rglob("*"):
            rel = path.relative_to(REPO)
            if path.is_file() and path.name != "generate.py" and "__pycache__" not in rel.parts:
                expected.add(f"synergy_assets/{rel.as_posix()}")
    return expected


def test_the_wheel_holds_every_module_and_bundled_file(venv: Venv) -> None:
    names = set(zipfile.ZipFile(venv.wheel).namelist())
    missing = sorted(_expected_wheel_files() - names)
    assert not missing, (f"the wheel lacks {missing}: add the package to [tool.setuptools] packages or the file "
                         "pattern to [tool.setuptools.package-data] in pyproject.toml")
    assert not [n for n in names if n.endswith("generate.py")], "the model generators write into the checkout"
    assert not [n for n in names if n.startswith("benchmarks/")], "the benchmarks run from the source tree only"


def test_the_wheel_registers_the_gymnasium_ids_when_gymnasium_is_imported(venv: Venv, tmp_path: Path) -> None:
    """The wheel's synergy_gym.pth lands in the venv's site-packages and ``gymnasium.make`` takes the plain ids,
    the envs coming from the venv's packages."""
    site = venv.root / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" / "site-packages"
    assert (site / "synergy_gym.pth").read_text() == (REPO / "synergy_gym.pth").read_text()
    probe = ("import json, sys, gymnasium, synergy_gym\nout = {'hook': synergy_gym.__file__}\n"
             "for env_id in ('synergy/Punch-v0', 'synergy/CPGBiped-v0'):\n"
             "    env = gymnasium.make(env_id, render_mode='rgb_array')\n    env.reset(seed=0)\n"
             "    out[env_id] = [env.spec.id, list(env.render().shape), sys.modules[type(env.unwrapped).__module__]"
             ".__file__]\n    env.close()\nprint(json.dumps(out))\n")
    out = json.loads(venv.run(venv.python, "-c", probe, cwd=tmp_path).stdout.strip().splitlines()[-1])
    for env_id in ("synergy/Punch-v0", "synergy/CPGBiped-v0"):
        made_id, shape, module_file = out[env_id]
        assert made_id == env_id and shape == [240, 320, 3]
        assert Path(module_file).resolve().is_relative_to(site.resolve()), module_file
    assert Path(out["hook"]).resolve().is_relative_to(site.resolve()), out["hook"]


def test_bench_from_the_wheel_says_in_one_line_that_the_benchmarks_ship_with_the_source(venv: Venv,
                                                                                        tmp_path: Path) -> None:
    proc = subprocess.run([str(venv.synergy), "bench", "ingest"], cwd=tmp_path, env=venv.env, capture_output=True,
                          text=True, check=False)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "the benchmarks ship with the source tree" in proc.stderr, proc.stderr


def test_the_venv_imports_the_wheel_and_its_bundled_files_not_the_checkout(venv: Venv, tmp_path: Path) -> None:
    probe = ("import json, pipeline, synergy_cpg_biped.model as cpg\n"
             "from pipeline.resources import DATA, MARKERSETS, MODELS, bundled\n"
             "from pipeline.robot.description import find_robot\n"
             f"print(json.dumps([pipeline.__file__, str(bundled(MODELS)), str(bundled(DATA, {CLIP!r})),\n"
             "                  str(bundled(MARKERSETS, 'markersets')), str(find_robot('hoap2')),\n"
             "                  str(cpg.model_path())]))\n")
    paths = json.loads(venv.run(venv.python, "-c", probe, cwd=tmp_path).stdout)
    site = (venv.root / "lib").resolve()
    outside = [p for p in paths if not Path(p).resolve().is_relative_to(site)]
    assert not outside, f"read from outside the venv: {outside}"
    assert all(Path(p).exists() for p in paths)


def test_a_stage_runs_from_an_empty_folder_outside_the_checkout(venv: Venv, tmp_path: Path) -> None:
    clip = venv.root / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" / "site-packages" / \
        "synergy_assets" / "data" / CLIP
    venv.run(venv.synergy, "ingest", clip, "--out", "ingest", cwd=tmp_path)
    venv.run(venv.synergy, "retarget", "ingest/01_ingest", "--robot", "hoap2", "--out", "wheel", cwd=tmp_path)
    ingest = json.loads((tmp_path / "ingest" / "01_ingest" / "meta.json").read_text())
    assert ingest["fields"]["source"]["sha256"] == hashlib.sha256((REPO / "data" / CLIP).read_bytes()).hexdigest()
    # the checkout's own install retargets the same motion
    subprocess.run([sys.executable, "-c", "import sys; from pipeline.cli import main; sys.exit(main())", "retarget",
                    "ingest/01_ingest", "--robot", "hoap2", "--out", "checkout"], cwd=tmp_path, check=True,
                   capture_output=True, env={**venv.env, "PYTHONPATH": str(REPO)})
    with (np.load(tmp_path / "wheel" / "02_retarget" / "arrays.npz") as wheel,
          np.load(tmp_path / "checkout" / "02_retarget" / "arrays.npz") as checkout):
        assert wheel["joint_pos"].shape == (494, 21)
        for key in checkout.files:
            np.testing.assert_allclose(wheel[key], checkout[key], rtol=0, atol=1e-9, err_msg=key)
    report = json.loads((tmp_path / "wheel" / "02_retarget" / "meta.json").read_text())["fields"]["report"]
    assert report["marker_set"] == "cmu41"
    assert report["keypoint_rms_m"] < 0.02
