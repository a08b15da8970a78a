"""Find the artifacts an artifact was made from, through its ``meta.json`` (inputs and input hashes).

``synergy select FEATURES`` needs the retarget folder(s) the feature basis was fitted on as well (the
manipulability is evaluated along the demonstration): :func:`fitted_on` finds them, so the stage-by-stage path
works with the features folder alone. A features stage records ``input`` folders when it was given some, else
it was fed by the ``02_retarget`` folder of its own run; each candidate counts only when its content hash is the
one recorded in ``input_hashes`` (a retarget rerun since, or a moved folder, is an error naming what to pass).
"""

from __future__ import annotations

from pathlib import Path

from pipeline.errors import ConfigError
from pipeline.stages import STAGE_DIRS
from pipeline.store import read_meta


def fitted_on(features: Path) -> list[Path]:
    """The retarget folders the feature basis in ``features`` was fitted on, in input order.

    Returns [] when ``features`` does not hold a feature basis (the stage then reports the wrong kind itself);
    raises a ConfigError naming the folder it looked for when one is missing or has changed since.
    """
    meta = read_meta(features)
    if meta.get("kind") != "feature_basis":
        return []
    hashes = meta.get("input_hashes", {})
    keys = [k for k in hashes if k.startswith("trajectory_") and k.rsplit("_", 1)[-1].isdigit()]
    wanted = [hashes[k] for k in sorted(keys, key=lambda k: int(k.rsplit("_", 1)[-1]))]
    recorded = [Path(p) for p in meta.get("extra", {}).get("inputs", []) or []]
    candidates = recorded or [features.parent / STAGE_DIRS["retarget"]]
    usage = (f"synergy select needs the retarget folder(s) the features were fitted on as well: pass them after the "
             f"features folder, `synergy select {features} RETARGET_FOLDER...`")
    if len(candidates) != len(wanted):
        raise ConfigError(f"{features}/meta.json records {len(wanted)} input trajectories but {len(candidates)} "
                          f"input folders; {usage}", path=str(features))
    found: list[Path] = []
    for folder, content in zip(candidates, wanted, strict=True):
        if not (folder / "meta.json").is_file():
            raise ConfigError(f"{features} was fitted on {folder}, which is not there (moved or deleted); {usage}",
                              path=str(folder))
        if read_meta(folder).get("content_hash") != content:
            raise ConfigError(f"{features} was fitted on {folder}, which has changed since (rerun or replaced); "
                              f"rerun the features stage, or {usage}", path=str(folder))
        found.append(folder)
    return found
