"""Write docs/img/g1_squat.png: the G1 feature-space squat at its lowest point (whole shared squat clip, every stage at
its defaults: the squat's ``xi_gain = "auto"`` takes G1's robot.toml ``[tasks.squat] xi_gain = 5``, the null-space
pull towards the demonstration's posture, which moves the arms as the human's).

Run from the repository root: ``python docs/img/g1_squat_frame.py`` (about 10 s; needs offscreen rendering).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from pipeline.render import render_video  # noqa: E402
from pipeline.robot import load_robot  # noqa: E402
from pipeline.stages import StageContext  # noqa: E402
from pipeline.store import Provenance, save_artifact  # noqa: E402
from plugins.features.extractors import PcaConfig, PcaExtractor  # noqa: E402
from plugins.riley import RileyConfig, RileyRetargeter  # noqa: E402
from plugins.select_manipulability import ManipulabilitySelector, ManipulabilitySelectorConfig  # noqa: E402
from plugins.squat import SquatExecutor, SquatExecutorConfig  # noqa: E402
from plugins.trc_ingest import TrcIngester  # noqa: E402


def main() -> None:
    ctx = StageContext(robot_name="g1", show_progress=False)
    clip = REPO / "data" / "addbiomech_subject4_squats1.trc"
    motion = TrcIngester(TrcIngester.Config(plot=False)).read(clip, ctx)
    demo = RileyRetargeter(RileyConfig(plot=False)).retarget(motion, ctx)
    basis = PcaExtractor(PcaConfig(plot=False)).extract([demo], ctx)
    space = ManipulabilitySelector(ManipulabilitySelectorConfig(plot=False)).select(basis, [demo], ctx)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "02_retarget"
        save_artifact(demo, folder, Provenance(stage="retarget", plugin="riley", plugin_version="0.1.0"))
        config = SquatExecutorConfig(plot=False, demonstration=str(folder))  # xi_gain "auto": robot.toml's 5
        rollout = SquatExecutor(config).execute(space, ctx)
        robot = load_robot("g1")
        i = int(np.argmin(rollout.com[:, 2]))
        q = robot.q(rollout.base_pos[i], rollout.base_quat[i], rollout.joint_pos[i])
        result = render_video(robot, np.array([q, q]), Path(tmp) / "frame.gif", fps=2.0, size=(480, 360),
                              time_overlay=False, video_format="gif")
        with Image.open(result.path) as image:
            image.seek(0)
            image.convert("RGB").save(REPO / "docs" / "img" / "g1_squat.png")
    s = rollout.summary_stats
    print(f"lowest point at t = {rollout.time[i]:.2f} s, feet moved {s['feet_moved_mm']:.2f} mm, arms "
          f"{s['rom_arms_ratio']:.2f} of the human's range, xi_gain {s['xi_gain']:g} ({s['xi_gain_source']})")


if __name__ == "__main__":
    main()
