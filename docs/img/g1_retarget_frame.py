"""Write docs/img/g1_retarget.png: one frame (t = 1.5 s, mid-stride) of riley's retarget video
of the basketball clip on G1, as ``synergy demo --robot g1`` makes it (riley at its defaults, ``video = true``: the
robot's collision primitives, the scaled keypoint targets as spheres, the scaled human as a stick figure beside it).

Run from the repository root: ``MUJOCO_GL=egl python docs/img/g1_retarget_frame.py`` (about 13 s on the loaded
2-core machine: the retarget and its 124-frame video; needs offscreen rendering and imageio-ffmpeg to read it back).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import imageio.v3 as iio
from PIL import Image

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from pipeline.stages import StageContext  # noqa: E402
from plugins.c3d_ingest import C3dIngester  # noqa: E402
from plugins.riley import RileyConfig, RileyRetargeter  # noqa: E402

FRAME_TIME = 1.5
"""[s] the clip time of the frame written (the video's time stamp shows it)."""


def main() -> None:
    clip = REPO / "data" / "cmu_basketball_dribble_shoot.c3d"
    motion = C3dIngester(C3dIngester.Config(plot=False)).read(clip, StageContext())
    with tempfile.TemporaryDirectory() as tmp:
        ctx = StageContext(robot_name="g1", show_progress=False, extras_dir=Path(tmp))
        traj = RileyRetargeter(RileyConfig(plot=False, video=True)).retarget(motion, ctx)
        video = traj.report["video"]
        if not isinstance(video, dict) or video.get("file") is None:
            raise SystemExit(f"no retarget video: {video!r}; set MUJOCO_GL=egl (or install libosmesa6)")
        path = Path(tmp) / str(video["file"])
        fps = float(iio.immeta(path)["fps"])
        frame = iio.imread(path, index=round(FRAME_TIME * fps))
        Image.fromarray(frame).convert("RGB").save(REPO / "docs" / "img" / "g1_retarget.png")
    report = traj.report
    print(f"frame at t = {round(FRAME_TIME * fps) / fps:.2f} s of {video['frames']} ({video['backend']}); keypoint RMS "
          f"{100 * float(report['keypoint_rms_m']):.2f} cm, foot skate mean {float(report['foot_skate_mean_mm']):.2f} "
          "mm/frame")


if __name__ == "__main__":
    main()
