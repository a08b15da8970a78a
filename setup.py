"""The package list for setuptools (everything else is in pyproject.toml): the code packages found under
pipeline/ and plugins/, plus the bundled folders models/ and data/ mapped into the namespace package
synergy_assets (read through pipeline.resources). It is computed here because pyproject.toml can either find
packages or map folders, not both; plugins/cpg_biped is its own distribution; benchmarks/ stays in the source
tree (``synergy bench`` runs it from there).

Gymnasium registration: the package ``synergy_gym`` and the file ``synergy_gym.pth`` beside it in site-packages,
whose one line installs its import hook at interpreter start (Gymnasium 1.x loads no entry points). A
wheel gets the .pth through ``build_pth``, a sub-command of ``build`` that copies it to the top of build_lib; an
editable install (``pip install -e .``) keeps only a finder from build_lib, so there ``build_pth`` writes it
straight into the editable wheel's root (``install_lib``, where setuptools puts what is installed as is, like
scripts and data). ``pip uninstall`` removes it with the rest (it is in the wheel's RECORD).
"""

from __future__ import annotations

import os

from setuptools import Command, find_packages, setup
from setuptools.command.build import build

ASSETS = {"synergy_assets.models": "models", "synergy_assets.data": "data"}
PTH = "synergy_gym.pth"


class build_pth(Command):
    """Copy synergy_gym.pth to the top of the wheel (site-packages once installed), editable or not."""

    description = f"copy {PTH} to the top of the wheel"
    user_options: list[tuple[str, str | None, str]] = []  # noqa: RUF012 (setuptools' interface)

    def initialize_options(self) -> None:
        self.build_lib: str | None = None
        self.editable_mode = False  # set by setuptools' editable_wheel

    def finalize_options(self) -> None:
        self.set_undefined_options("build", ("build_lib", "build_lib"))

    def run(self) -> None:
        # build_lib normally; in editable mode setuptools has set install_lib to the editable wheel's root
        target = self.get_finalized_command("install").install_lib if self.editable_mode else self.build_lib
        assert target is not None
        self.mkpath(target)
        self.copy_file(PTH, os.path.join(target, PTH))

    def get_outputs(self) -> list[str]:
        return [os.path.join(self.build_lib or "", PTH)]

    def get_source_files(self) -> list[str]:
        return [PTH]


class build_with_pth(build):
    sub_commands = [*build.sub_commands, ("build_pth", None)]  # noqa: RUF012


setup(packages=[*find_packages(include=["pipeline", "pipeline.*", "plugins", "plugins.*", "synergy_gym"],
                               exclude=["plugins.cpg_biped", "plugins.cpg_biped.*"]), *ASSETS],
      package_dir=ASSETS, cmdclass={"build": build_with_pth, "build_pth": build_pth})
