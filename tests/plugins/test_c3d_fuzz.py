"""Corrupted C3D bytes give the project's own input error, never another exception or a hang."""

from __future__ import annotations

from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pipeline.errors import DataError
from pipeline.stages import StageContext
from plugins.c3d_ingest import C3dIngester, C3dIngesterConfig

from ..conftest import clip

ORIGINAL = clip("cmu_basketball_dribble_shoot.c3d").read_bytes()


@settings(max_examples=40, deadline=5000, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.integers(0, len(ORIGINAL)),
       flips=st.lists(st.tuples(st.integers(0, 4095), st.integers(0, 255)), max_size=8))
def test_corrupted_bytes_raise_only_data_error(tmp_path_factory, cut: int, flips: list[tuple[int, int]]):
    data = bytearray(ORIGINAL[:cut])
    for pos, value in flips:
        if pos < len(data):
            data[pos] = value
    path = Path(tmp_path_factory.mktemp("fuzz")) / "corrupt.c3d"
    path.write_bytes(bytes(data))
    try:
        motion = C3dIngester(C3dIngesterConfig(plot=False)).read(path, StageContext())
    except DataError as exc:
        assert "corrupt.c3d" in str(exc)
    else:
        assert motion.markers.shape[-1] == 3
