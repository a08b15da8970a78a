"""A broken third-party plugin is reported once and refused only when used; it never bricks the CLI."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import types
from pathlib import Path

import pytest

from pipeline import hookimpl
from pipeline.errors import PluginError
from pipeline.plugins import build_registry
from pipeline.stages import Ingester

from .conftest import REPO

CLIP = REPO / "data" / "cmu_basketball_dribble_shoot.c3d"

BROKEN = {
    "pyproject.toml": """
        [build-system]
        requires = ["setuptools>=61"]
        build-backend = "setuptools.build_meta"
        [project]
        name = "synergy-broken-demo"
        version = "0.3.0"
        [project.entry-points.synergy]
        broken_import = "synergy_broken_demo.needs_missing"
        broken_hook = "synergy_broken_demo.bad_hook"
    """,
    "synergy_broken_demo/__init__.py": "",
    "synergy_broken_demo/needs_missing.py": "import a_module_that_is_not_installed_anywhere  # noqa: F401\n",
    "synergy_broken_demo/bad_hook.py": '''
        from pipeline import hookimpl

        @hookimpl
        def synergy_ingesters():
            return [dict]
    ''',
}


@pytest.fixture(scope="module")
def broken_site(tmp_path_factory) -> Path:
    """The broken distribution, installed by pip into its own site folder."""
    root = tmp_path_factory.mktemp("broken")
    pkg = root / "pkg"
    for rel, text in BROKEN.items():
        (pkg / rel).parent.mkdir(parents=True, exist_ok=True)
        (pkg / rel).write_text(textwrap.dedent(text).lstrip())
    site = root / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                    "--target", str(site), str(pkg)], check=True, capture_output=True)
    return site


def _synergy(site: Path, tmp_path: Path, *args: str, **env: str) -> subprocess.CompletedProcess[str]:
    full_env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(REPO)]), **env}
    return subprocess.run([sys.executable, "-m", "pipeline.cli", *args], env=full_env, cwd=tmp_path,
                          capture_output=True, text=True)


def test_a_broken_plugin_leaves_an_unrelated_ingest_working_and_is_warned_about_once(broken_site, tmp_path):
    ran = _synergy(broken_site, tmp_path, "ingest", str(CLIP), "--out", str(tmp_path / "clip"))
    assert ran.returncode == 0, ran.stderr
    assert (tmp_path / "clip" / "01_ingest" / "meta.json").is_file()
    warnings = [line for line in ran.stderr.splitlines() if "warning: plugin" in line]
    assert len(warnings) == 2, ran.stderr
    imp = next(w for w in warnings if "'broken_import'" in w)
    assert "synergy-broken-demo 0.3.0" in imp and "ModuleNotFoundError" in imp
    assert "a_module_that_is_not_installed_anywhere" in imp and "SYNERGY_DISABLE_PLUGINS=broken_import" in imp
    hook = next(w for w in warnings if "'broken_hook'" in w)
    assert "expected a subclass of pipeline.stages.Ingester" in hook


@pytest.mark.parametrize("env", [{"SYNERGY_DISABLE_PLUGINS": "broken_import, broken_hook"},
                                 {"SYNERGY_DISABLE_PLUGINS": "synergy-broken-demo"},
                                 {"SYNERGY_NO_EXTERNAL_PLUGINS": "1"}])
def test_disabled_plugins_are_not_imported_and_not_warned_about(broken_site, tmp_path, env):
    ran = _synergy(broken_site, tmp_path, "plugins", "--json", **env)
    assert ran.returncode == 0, ran.stderr
    assert "warning" not in ran.stderr
    names = {(r["stage"], r["name"]) for r in json.loads(ran.stdout)["plugins"]}
    assert ("ingest", "c3d") in names


def test_builtin_only_mode_drops_other_distributions(broken_site, tmp_path):
    ran = _synergy(broken_site, tmp_path, "plugins", "--json", SYNERGY_NO_EXTERNAL_PLUGINS="1")
    sources = {r["source"].split(" ")[0] for r in json.loads(ran.stdout)["plugins"]}
    assert sources == {"synergy"}, sources  # the cpg_biped distribution is external too


def test_asking_for_a_plugin_that_failed_to_load_says_so(broken_site, tmp_path):
    cfg = tmp_path / "run.toml"
    cfg.write_text(f'[run]\nname = "x"\noutput = "{tmp_path / "runs"}"\n'
                   f'[ingest]\nplugin = "broken_import"\nsource = "{CLIP}"\n')
    ran = _synergy(broken_site, tmp_path, "run", str(cfg))
    assert ran.returncode == 2
    err = [line for line in ran.stderr.splitlines() if "warning" not in line]
    assert len(err) == 1, ran.stderr
    assert "unknown ingest plugin 'broken_import'" in err[0]
    assert "plugin 'broken_import' (synergy-broken-demo 0.3.0" in err[0] and "failed to load" in err[0]
    assert not (tmp_path / "runs").exists()


class _Good(Ingester):
    """A valid ingester for the isolation test."""

    name = "good_one"

    def ingest(self, source, ctx):  # pragma: no cover - never run
        raise NotImplementedError


def _module(name: str, **attrs) -> types.ModuleType:
    mod = types.ModuleType(name)
    for k, v in attrs.items():
        setattr(mod, k, v)
    return mod


def test_isolated_registry_keeps_the_good_plugins_and_lists_the_bad_one():
    @hookimpl
    def synergy_ingesters():
        return [_Good]

    @hookimpl
    def synergy_executors():
        return [dict]

    good = _module("good_mod", synergy_ingesters=synergy_ingesters)
    bad = _module("bad_mod", synergy_executors=synergy_executors)
    modules = [("good", good, "good-src"), ("bad", bad, "bad-src")]
    with pytest.raises(PluginError, match=r"expected a subclass of pipeline\.stages\.Executor"):
        build_registry(modules)
    registry = build_registry(modules, isolate=True)
    assert registry.names("ingest") == ["good_one"] and registry.names("execute") == []
    assert [b.name for b in registry.broken] == ["bad"]
    assert not registry.manager.is_registered(bad)


def test_synergy_plugins_lists_the_broken_plugins_with_their_error(broken_site, tmp_path):
    text = _synergy(broken_site, tmp_path, "plugins")
    assert text.returncode == 0, text.stderr
    listed = text.stdout.split("failed to load", 1)[1].splitlines()
    imp = next(line for line in listed if line.strip().startswith("broken_import (synergy-broken-demo 0.3.0"))
    assert "ModuleNotFoundError" in imp and "a_module_that_is_not_installed_anywhere" in imp
    assert any(line.strip().startswith("broken_hook ") and "expected a subclass" in line for line in listed)
    doc = json.loads(_synergy(broken_site, tmp_path, "plugins", "--json").stdout)
    broken = {b["name"]: b for b in doc["broken"]}
    assert set(broken) == {"broken_import", "broken_hook"}
    assert broken["broken_import"]["source"].startswith("synergy-broken-demo 0.3.0")
    assert "ModuleNotFoundError: No module named 'a_module_that_is_not_installed_anywhere'" in \
        broken["broken_import"]["error"]


@pytest.mark.parametrize("where", ["before", "after"])
def test_the_no_external_plugins_flag_skips_every_third_party_plugin(broken_site, tmp_path, where):
    args = ["--no-external-plugins", "plugins", "--json"] if where == "before" else \
        ["plugins", "--json", "--no-external-plugins"]
    ran = _synergy(broken_site, tmp_path, *args)
    assert ran.returncode == 0, ran.stderr
    assert "warning" not in ran.stderr
    doc = json.loads(ran.stdout)
    assert doc["broken"] == [] and {r["source"].split(" ")[0] for r in doc["plugins"]} == {"synergy"}
    ingest = _synergy(broken_site, tmp_path, "ingest", str(CLIP), "--out", str(tmp_path / "c"),
                      "--no-external-plugins")
    assert ingest.returncode == 0 and "warning" not in ingest.stderr, ingest.stderr
