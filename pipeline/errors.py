"""One exception hierarchy for Synergy.

Every error says what was wrong, the bad value, what is allowed and how to fix it, and keeps the
evidence (file, frames, keys) as attributes so that callers and tests can inspect it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any


class SynergyError(Exception):
    """Root of every error Synergy raises on purpose.

    ``evidence`` holds the facts behind the message (file, frame indices, marker or key names).
    """

    exit_code = 1

    def __init__(self, message: str, **evidence: Any) -> None:
        super().__init__(message)
        self.message = message
        self.evidence: Mapping[str, Any] = evidence

    def __str__(self) -> str:
        return self.message


class InputError(SynergyError, ValueError):
    """Bad input from the user: a file, a config, an artifact. Exit code 2 on the command line."""

    exit_code = 2


class ConfigError(InputError):
    """A run config or CLI option is wrong (unknown stage, plugin or key, wrong type, missing key)."""


class ArtifactError(InputError):
    """An artifact is malformed: wrong shape, dtype, non-finite values, bad or missing files."""


class DataError(InputError):
    """An input data file (mocap, bag) is unreadable, truncated, or lacks what the stage needs."""

    @classmethod
    def in_file(cls, source: object, problem: str, fix: str, **evidence: Any) -> DataError:
        """``<file>: <problem>; <fix>``, keeping the path (and any other evidence)."""
        return cls(f"{source}: {problem}; {fix}", path=str(source), **evidence)


class OutputError(InputError):
    """A file or folder cannot be written or read by the operating system (read-only, full disk, a file
    where a folder should be). The message names the path and the OS reason."""

    @classmethod
    def from_os(cls, exc: OSError, path: object, doing: str = "write") -> OutputError:
        """``cannot <doing> <path>: <reason>; <fix>`` from an OSError (its own filename wins when set)."""
        where = exc.filename if exc.filename is not None else path
        reason = exc.strerror or str(exc) or type(exc).__name__
        return cls(f"cannot {doing} {where}: {reason}; free disk space, fix the permissions or choose another "
                   "[run] output folder", path=str(where), errno=exc.errno)


class RobotError(InputError):
    """A robot description is missing or inconsistent."""


class PluginError(SynergyError):
    """A plugin could not be found, loaded or validated (misspelt hook, duplicate name)."""

    exit_code = 2


class RunExistsError(SynergyError):
    """A run folder already exists and neither ``--force`` nor ``--resume`` was given."""

    exit_code = 2


class RunBusyError(SynergyError):
    """A run folder (or artifact folder) is locked by another synergy process that is writing it."""

    exit_code = 2


class StageError(SynergyError):
    """A stage failed while running; earlier results are kept."""
