"""The error hierarchy (pipeline.errors): what callers catch, the exit codes, the messages and the evidence."""

from __future__ import annotations

import inspect
from pathlib import Path

import pytest

from pipeline import errors
from pipeline.errors import (
    ArtifactError,
    ConfigError,
    DataError,
    InputError,
    OutputError,
    PluginError,
    RobotError,
    RunBusyError,
    RunExistsError,
    StageError,
    SynergyError,
)

USER_FIXABLE = (InputError, ConfigError, ArtifactError, DataError, OutputError, RobotError, PluginError,
                RunExistsError, RunBusyError)


def test_every_error_class_is_a_documented_synergy_error() -> None:
    classes = [c for _, c in inspect.getmembers(errors, inspect.isclass) if c.__module__ == errors.__name__]
    assert {SynergyError, StageError, *USER_FIXABLE} <= set(classes)
    assert all(issubclass(c, SynergyError) and (c.__doc__ or "").strip() for c in classes)


def test_input_errors_are_value_errors_and_exit_with_2() -> None:
    for cls in USER_FIXABLE:
        assert cls.exit_code == 2, cls
    for cls in (ConfigError, ArtifactError, DataError, OutputError, RobotError):
        assert issubclass(cls, InputError) and issubclass(cls, ValueError)
    assert SynergyError.exit_code == 1 and StageError.exit_code == 1  # a failure in a stage, not the user's input


def test_the_message_is_the_string_and_the_evidence_is_kept() -> None:
    error = ConfigError("[execute] duration = -5; it must be > 0", table="execute", key="duration", value=-5)
    assert str(error) == error.message == "[execute] duration = -5; it must be > 0"
    assert dict(error.evidence) == {"table": "execute", "key": "duration", "value": -5}
    with pytest.raises(ValueError, match="duration = -5"):  # caught as a ValueError by generic callers
        raise error


def test_data_error_in_file_names_the_file_the_problem_and_the_fix() -> None:
    error = DataError.in_file(Path("clips/walk.c3d"), "frame 12 is truncated", "re-export the clip", frame=12)
    assert str(error) == "clips/walk.c3d: frame 12 is truncated; re-export the clip"
    assert dict(error.evidence) == {"path": "clips/walk.c3d", "frame": 12}


def test_output_error_from_a_real_os_error_names_the_path_and_the_reason(tmp_path: Path) -> None:
    missing = tmp_path / "no-such-folder" / "arrays.npz"
    with pytest.raises(OSError) as info:
        missing.open("xb")
    error = OutputError.from_os(info.value, tmp_path / "ignored", "write")
    assert str(error) == (f"cannot write {missing}: No such file or directory; free disk space, fix the permissions "
                          "or choose another [run] output folder")  # the OSError's own filename wins
    assert error.evidence["path"] == str(missing) and error.evidence["errno"] == info.value.errno


def test_output_error_without_a_filename_uses_the_given_path() -> None:
    error = OutputError.from_os(OSError(28, "No space left on device"), "runs/demo", "save")
    assert str(error).startswith("cannot save runs/demo: No space left on device; ")
    assert "\n" not in str(error)
