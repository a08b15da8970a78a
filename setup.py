"""The package list for setuptools (everything else is in pyproject.toml): the code packages found under
pipeline/ and plugins/, plus the bundled folders models/ and data/ mapped into the namespace package
synergy_assets (read through pipeline.resources). It is computed here because pyproject.toml can either find
packages or map folders, not both; plugins/cpg_biped is its own distribution; benchmarks/ stays in the source
tree (``synergy bench`` runs it from there)."""

from setuptools import find_packages, setup

ASSETS = {"synergy_assets.models": "models", "synergy_assets.data": "data"}

setup(packages=[*find_packages(include=["pipeline", "pipeline.*", "plugins", "plugins.*"],
                               exclude=["plugins.cpg_biped", "plugins.cpg_biped.*"]), *ASSETS],
      package_dir=ASSETS)
