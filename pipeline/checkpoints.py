"""Stage checkpoints that outlive an interrupted run: ``<run folder>/NN_<stage>.checkpoint/``.

A long stage (a learner) saves its partial progress in files under ``ctx.checkpoint_path(name)``. They live beside
the stage folder, not in the stage's temporary folder, so that Ctrl-C, a kill or a crash (whose temporary folder is
removed, or cleaned by the next run as stale) leaves them. The folder's ``checkpoint.json`` ties it to the stage's
``config_hash`` and ``input_hashes``: a run given ``--resume`` hands the stage a checkpoint of the same config and
inputs; any other checkpoint (a changed config, or a ``--force`` rerun) is moved aside to
``NN_<stage>.checkpoint-<its config hash>`` and kept, never used and never deleted. When the stage finishes, its
checkpoint files are copied into the stage folder (its extras) and the checkpoint folder is removed.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pipeline.errors import OutputError

SUFFIX = ".checkpoint"
KEY_FILE = "checkpoint.json"
RESERVED = (KEY_FILE, "arrays.npz", "meta.json")
"""Names a stage may not give a checkpoint file: the key, and the artifact files of the stage folder it goes to."""


class StageInterrupted(KeyboardInterrupt):
    """Ctrl-C during a stage that had saved a checkpoint: which stage, and where its checkpoint is kept."""

    def __init__(self, stage: str, folder: Path) -> None:
        super().__init__(f"{stage} interrupted; its checkpoint is kept in {folder}")
        self.stage = stage
        self.folder = folder


def checkpoint_folder(stage_folder: Path) -> Path:
    """The checkpoint folder of a stage folder: ``NN_<stage>`` -> ``NN_<stage>.checkpoint`` beside it."""
    return stage_folder.with_name(stage_folder.name + SUFFIX)


@dataclass
class StageCheckpoint:
    """The checkpoint folder of one stage of a run and the key (config and inputs) it must be of."""

    folder: Path
    key: dict[str, Any]
    """``stage``, ``plugin``, ``plugin_version``, ``config_hash``, ``input_hashes``: written to checkpoint.json."""

    @classmethod
    def beside(cls, stage_folder: Path, key: dict[str, Any]) -> StageCheckpoint:
        return cls(checkpoint_folder(stage_folder), dict(key))

    def saved_key(self) -> dict[str, Any] | None:
        """The key the folder's checkpoint.json holds; None when there is none or it cannot be read."""
        try:
            saved = json.loads((self.folder / KEY_FILE).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        return saved if isinstance(saved, dict) else None

    def matches(self) -> bool:
        """Whether the folder holds a checkpoint of this stage's config and inputs."""
        return self.saved_key() == self.key

    def files(self) -> list[Path]:
        """The checkpoint files the stage saved (not the key, not a writer's leftover temporary)."""
        if not self.folder.is_dir() or self.folder.is_symlink():
            return []
        return sorted(p for p in self.folder.iterdir()
                      if p.is_file() and not p.is_symlink() and p.name != KEY_FILE and ".tmp" not in p.name)

    def prepare(self, use: bool) -> Path | None:
        """Before the stage runs: keep a checkpoint of this key when ``use`` (``--resume``); move any other (or,
        without ``use``, every) existing checkpoint aside. Returns where it was moved, None when nothing was."""
        if not (self.folder.exists() or self.folder.is_symlink()):
            return None
        if use and self.matches():
            return None
        return self._set_aside()

    def _set_aside(self) -> Path:
        tag = str((self.saved_key() or {}).get("config_hash", "unknown"))[:12]
        target, i = self.folder.with_name(f"{self.folder.name}-{tag}"), 1
        while target.exists() or target.is_symlink():
            i += 1
            target = self.folder.with_name(f"{self.folder.name}-{tag}-{i}")
        try:
            self.folder.rename(target)
        except OSError as exc:
            raise OutputError.from_os(exc, self.folder, "move aside") from None
        return target

    def path(self, name: str) -> Path:
        """The path of checkpoint file ``name`` (the folder and its checkpoint.json are created on first use). The
        stage writes it atomically (a temporary file whose name holds ``.tmp``, then ``os.replace``)."""
        from pipeline.store import write_text_atomic  # NumPy: only for a stage that checkpoints

        if not name or Path(name).name != name or name in RESERVED or ".tmp" in name or name.startswith("."):
            raise ValueError(f"checkpoint file name {name!r}: give a plain file name, not one of {', '.join(RESERVED)}")
        if not self.matches():
            try:
                self.folder.mkdir(exist_ok=True)
            except OSError as exc:
                raise OutputError.from_os(exc, self.folder, "create") from None
            write_text_atomic(self.folder / KEY_FILE, json.dumps(self.key, indent=2, sort_keys=True) + "\n")
        return self.folder / name

    def copy_into(self, stage_tmp: Path) -> None:
        """Copy the checkpoint files into the stage's temporary folder (they become extras of the stage folder),
        skipping a name the stage's extras already use."""
        for file in self.files():
            if not (stage_tmp / file.name).exists():
                shutil.copy2(file, stage_tmp / file.name)

    def remove(self) -> None:
        """Remove the checkpoint folder (after its stage finished, or when it holds no progress)."""
        if self.folder.is_dir() and not self.folder.is_symlink():
            shutil.rmtree(self.folder, ignore_errors=True)

    def remove_if_empty(self) -> None:
        """Remove the folder when the stage saved nothing into it (only its checkpoint.json)."""
        if self.folder.is_dir() and not self.files() and self.matches():
            self.remove()
