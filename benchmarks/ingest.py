"""C3D ingest throughput against a bare ``c3d.Reader`` read of the same file, in the same run."""

from __future__ import annotations

import time
import warnings
from pathlib import Path
from typing import Any

import c3d

from benchmarks._data import clip, external_bag
from pipeline.stages import StageContext
from plugins.c3d_ingest import C3dIngester, C3dIngesterConfig

FILE = clip("cmu_135_02_karate_empi.c3d")


def _bare(path: Path) -> int:
    with path.open("rb") as fh, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reader = c3d.Reader(fh)
        return sum(1 for _ in reader.read_frames(copy=False))


def _best_interleaved(fns: list[Any], repeat: int = 7) -> list[float]:
    """Best time of each function, alternating them so that machine load affects both alike."""
    best = [float("inf")] * len(fns)
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            start = time.perf_counter()
            fn()
            best[i] = min(best[i], time.perf_counter() - start)
    return best


# the real TurtleBot MCAP (GPL-3.0, outside the repository) when SYNERGY_EXTERNAL_BAGS names it, else the PR2
# ROS 1 bag of tests/data (an old-style bag: rosbags.rosbag1.Reader with the Noetic typestore)
BAG = external_bag("ros2_mcap/evo_nav2_turtlebot.mcap") or clip("pr2_joint_states_indexed.bag")


def _bare_bag(path: Path) -> int:
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag1 import Reader
    from rosbags.typesys import Stores, get_typestore

    count = 0
    if path.suffix == ".bag":
        store = get_typestore(Stores.ROS1_NOETIC)
        with Reader(path) as ros1:
            for conn, _, raw in ros1.messages():
                store.deserialize_ros1(raw, conn.msgtype)
                count += 1
        return count
    with AnyReader([path]) as reader:
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            count += 1
    return count


def _bag_rows() -> list[dict[str, Any]]:
    from plugins.rosbag_ingest import RosbagIngester

    if not BAG.is_file():
        return [{"benchmark": "ingest_rosbag", "skipped": f"{BAG} not found"}]
    ingester = RosbagIngester(RosbagIngester.Config(plot=False))
    ctx = StageContext(show_progress=False)
    messages = _bare_bag(BAG)
    t_bare, t_ours = _best_interleaved([lambda: _bare_bag(BAG), lambda: ingester.read(BAG, ctx)], repeat=3)
    return [
        {"benchmark": "ingest_rosbag", "file": BAG.name, "messages": messages,
         "impl": "rosbags reader, deserialise all (baseline)", "messages_per_s": messages / t_bare},
        {"benchmark": "ingest_rosbag", "file": BAG.name, "messages": messages,
         "impl": "synergy rosbag ingester (read + resample (+ TF))", "messages_per_s": messages / t_ours},
        {"benchmark": "ingest_rosbag", "throughput_ratio_ours_over_bare": t_bare / t_ours},
    ]


def run() -> list[dict[str, Any]]:
    if not FILE.is_file():
        return [{"benchmark": "ingest_c3d", "skipped": f"{FILE} not found"}]
    ingester = C3dIngester(C3dIngesterConfig(plot=False))
    ctx = StageContext(show_progress=False)
    frames = _bare(FILE)
    t_bare, t_ours = _best_interleaved([lambda: _bare(FILE), lambda: ingester.read(FILE, ctx)])
    return [
        {"benchmark": "ingest_c3d", "file": FILE.name, "frames": frames, "impl": "c3d.Reader (baseline)",
         "frames_per_s": frames / t_bare},
        {"benchmark": "ingest_c3d", "file": FILE.name, "frames": frames, "impl": "synergy c3d ingester",
         "frames_per_s": frames / t_ours},
        {"benchmark": "ingest_c3d", "throughput_ratio_ours_over_bare": t_bare / t_ours, "goal": 0.8},
        *_bag_rows(),
    ]
