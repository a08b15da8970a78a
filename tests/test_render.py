"""Offscreen video rendering (pipeline.render) with real MuJoCo rendering, read back with imageio / Pillow.

Rendering must work on this machine (Mesa EGL on the CPU): when it does not, these tests fail with the
reason instead of skipping, because a skipped test would hide a missing feature.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import imageio.v2 as iio
import numpy as np
import pytest
from PIL import Image

from pipeline import render
from pipeline.artifacts import RobotTrajectory, Rollout
from pipeline.errors import InputError, SynergyError
from pipeline.render import RenderError, RenderingUnavailableError, backend, inputs, render_video
from pipeline.robot import Robot, load_robot

from .conftest import REPO

N_FRAMES = 30
N_MARKERS = 5
MOVED_JOINTS = {"l_shoulder_pitch": -1.4, "r_shoulder_roll": -0.8, "l_elbow": -1.2, "r_hip_pitch": -0.6}


@pytest.fixture(scope="module", autouse=True)
def require_rendering() -> None:
    if not render.rendering_available():
        reasons = [r for p in (backend._inprocess_probe(), backend._child_probe()) for r in p.reasons]
        pytest.fail("offscreen MuJoCo rendering is unavailable on this machine, so pipeline.render cannot be "
                    f"tested: {'; '.join(reasons)}. {render.ENABLE_HINT}")


@pytest.fixture(scope="module")
def robot() -> Robot:
    return load_robot("hoap2")


def moving_frames(robot: Robot, n: int = N_FRAMES) -> np.ndarray:
    """The stand pose with a few joints swept from 0 to MOVED_JOINTS over n frames (Pinocchio q)."""
    frames = np.tile(robot.pose_q("stand"), (n, 1))
    ramp = np.linspace(0.0, 1.0, n)
    for name, delta in MOVED_JOINTS.items():
        frames[:, 7 + robot.joint_names.index(name)] += delta * ramp
    return frames


def marker_points(frames: np.ndarray, k: int = N_MARKERS) -> np.ndarray:
    """(T, k, 3) points in a row in front of the chest, following the pelvis."""
    offsets = np.array([[0.12, -0.16 + 0.08 * i, 0.08] for i in range(k)])
    return frames[:, None, :3] + offsets[None]


def marker_pixels(image: np.ndarray) -> int:
    """Pixels of the markers' magenta (DEFAULT_POINT_RGBA) after lighting and compression."""
    r, g, b = (image[..., c].astype(int) for c in range(3))
    return int(np.sum((r > 140) & (b > 90) & (g < 90) & (r - g > 100)))


def read_mp4(path: Path) -> list[np.ndarray]:
    reader: Any = iio.get_reader(path, format="FFMPEG")
    with reader:
        return [np.asarray(frame) for frame in reader]


def read_gif(path: Path) -> list[np.ndarray]:
    with Image.open(path) as gif:
        out = []
        for i in range(getattr(gif, "n_frames", 1)):
            gif.seek(i)
            out.append(np.asarray(gif.convert("RGB")))
        return out


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


# -- MP4 ---------------------------------------------------------------------------------------------------
def test_mp4_of_a_moving_robot_with_marker_spheres(robot: Robot, tmp_path: Path) -> None:
    frames = moving_frames(robot)
    mj_samples = robot.mj_model.vis.quality.offsamples
    result = render_video(robot, frames, tmp_path / "clip.mp4", fps=30, points=marker_points(frames))

    assert result.path == tmp_path / "clip.mp4" and result.path.stat().st_size > 1000
    assert (result.video_format, result.frames, result.fps, result.size, result.stride) == ("mp4", 30, 30.0,
                                                                                            (320, 240), 1)
    assert not result.isolated and result.backend in render.BACKENDS
    assert leftovers(tmp_path) == [], "the temporary file must be renamed onto the video"
    assert robot.mj_model.vis.quality.offsamples == mj_samples, "the robot's shared MjModel must not change"

    video = read_mp4(result.path)
    assert len(video) == N_FRAMES
    assert all(f.shape == (240, 320, 3) for f in video)
    changed = np.abs(video[0].astype(int) - video[-1].astype(int)).max(axis=-1) > 40
    assert changed.sum() > 300, f"the robot should visibly move; only {changed.sum()} pixels changed"
    assert marker_pixels(video[0]) > 40 and marker_pixels(video[-1]) > 40, "marker spheres should be visible"

    control = render_video(robot, frames[:2], tmp_path / "no_markers.mp4", fps=30)
    assert all(marker_pixels(f) == 0 for f in read_mp4(control.path)), "magenta must come from the spheres"


def test_stride_and_max_frames_keep_long_clips_cheap(robot: Robot, tmp_path: Path) -> None:
    frames = moving_frames(robot, 200)
    result = render_video(robot, frames, tmp_path / "long.mp4", fps=200, max_frames=12, size=(160, 120))
    assert result.stride == 17 and result.frames == 12 and result.fps == pytest.approx(200 / 17)
    assert len(read_mp4(result.path)) == 12
    assert inputs.stride_for(1000, 120.0, None, 900, 30.0) == 4  # 120 Hz mocap -> 30 fps video
    assert inputs.stride_for(1000, 120.0, 2, None, 30.0) == 2  # an explicit stride wins over max_fps


def figure_pixels(image: np.ndarray) -> int:
    """Pixels of the stick figure's green (DEFAULT_FIGURE_RGBA) after lighting and compression."""
    r, g, b = (image[..., c].astype(int) for c in range(3))
    return int(np.sum((g > 120) & (g - r > 60) & (g - b > 60)))


def test_time_stamp_is_drawn_into_each_frame(robot: Robot, tmp_path: Path) -> None:
    still = np.tile(robot.pose_q("stand"), (3, 1))  # the robot does not move: only the stamp changes
    stamped = read_mp4(render_video(robot, still, tmp_path / "t.mp4", fps=2, size=(320, 240)).path)
    plain = read_mp4(render_video(robot, still, tmp_path / "p.mp4", fps=2, size=(320, 240),
                                  time_overlay=False).path)
    box = (slice(0, 40), slice(0, 120))  # top-left corner: "t = 0.50 s" at a 15 px font
    changed = np.abs(stamped[0].astype(int) - stamped[2].astype(int)).max(axis=-1) > 60
    assert changed[box].sum() > 20, "t = 0.00 s and t = 1.00 s must differ in the stamp"
    outside = changed.copy()
    outside[box] = False
    assert outside.sum() == 0, "only the stamp may change while the robot stands still"
    assert np.abs(plain[0].astype(int) - plain[2].astype(int)).max() < 30, "no stamp: the frames are alike"
    inner = (slice(4, 22), slice(4, 70))  # inside the black box
    assert (stamped[0][inner].max(axis=-1) < 40).mean() > 0.5, "the stamp sits on a black box"
    assert (stamped[0][box].min(axis=-1) > 200).sum() > 20, "in white text"
    assert (plain[0][inner].max(axis=-1) < 40).mean() < 0.05, "the black box comes from the overlay"


def test_time_label_and_draw_time() -> None:
    from pipeline.render.overlay import draw_time, time_label

    frame = np.full((120, 160, 3), 128, dtype=np.uint8)
    assert time_label(1.234) == "t = 1.23 s"
    assert not np.array_equal(draw_time(frame, 0.0), draw_time(frame, 1.0))
    assert np.array_equal(draw_time(frame, 0.5), draw_time(frame, 0.5)) and frame.max() == 128  # frame untouched


def test_stick_figure_is_drawn_beside_the_robot(robot: Robot, tmp_path: Path) -> None:
    frames = moving_frames(robot, 4)
    joints = frames[:, None, :3] + np.array([[0, 0, 0], [0, 0, 0.15], [0, 0, 0.25], [0, 0.05, -0.12],
                                             [0, 0.05, -0.25]])[None]
    bones = [(0, 1), (1, 2), (0, 3), (3, 4)]
    result = render_video(robot, frames, tmp_path / "fig.mp4", fps=30, size=(480, 360), points=marker_points(frames),
                          figure=render.StickFigure(joints, bones=bones))
    video = read_mp4(result.path)
    assert result.size == (480, 360) and video[0].shape == (360, 480, 3)
    green = [figure_pixels(f) for f in video]
    assert min(green) > 150, f"the figure's bones must be visible, got {green} green pixels"
    r, g, b = (video[0][..., c].astype(int) for c in range(3))
    columns = np.nonzero((g > 120) & (g - r > 60) & (g - b > 60))[1]
    on_robot = np.nonzero((r > 140) & (b > 90) & (g < 90) & (r - g > 100))[1]  # the magenta points on the robot
    assert columns.mean() > 0.55 * 480 and columns.mean() > on_robot.mean() + 60, "figure right of the robot"
    no_figure = read_mp4(render_video(robot, frames[:1], tmp_path / "none.mp4", fps=30, size=(480, 360)).path)
    assert figure_pixels(no_figure[0]) == 0, "green must come from the figure"
    bones_only = read_mp4(render_video(robot, frames, tmp_path / "joints.mp4", fps=30, size=(480, 360),
                                       figure=render.StickFigure(joints)).path)
    assert figure_pixels(bones_only[0]) < green[0] / 2, "the capsules (bones) add most of the figure"
    with pytest.raises(InputError, match=r"figure.bones has an index outside 0\.\.4"):
        render_video(robot, frames, tmp_path / "bad.mp4", fps=30, figure=render.StickFigure(joints, bones=[(0, 5)]))
    with pytest.raises(InputError, match=r"figure.points has shape \(4, 5, 2\)"):
        render_video(robot, frames, tmp_path / "bad.mp4", fps=30, figure=render.StickFigure(joints[..., :2]))


# -- GIF -----------------------------------------------------------------------------------------------------
def test_gif_when_forced(robot: Robot, tmp_path: Path) -> None:
    frames = moving_frames(robot, 8)
    result = render_video(robot, frames, tmp_path / "clip.mp4", fps=10, points=marker_points(frames),
                          video_format="gif", size=(161, 121))  # odd sizes are fine for GIF
    assert result.path == tmp_path / "clip.gif" and result.video_format == "gif"
    assert not (tmp_path / "clip.mp4").exists() and leftovers(tmp_path) == []
    gif = read_gif(result.path)
    assert len(gif) == 8 and gif[0].shape == (121, 161, 3)
    assert marker_pixels(gif[0]) > 10
    assert np.abs(gif[0].astype(int) - gif[-1].astype(int)).max() > 40
    with Image.open(result.path) as im:
        assert im.info["duration"] == 100 and im.info["loop"] == 0


def test_gif_fallback_when_ffmpeg_is_missing(robot: Robot, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("IMAGEIO_FFMPEG_EXE", str(tmp_path / "no-such-ffmpeg"))
    frames = moving_frames(robot, 3)
    with pytest.warns(RuntimeWarning, match="ffmpeg not found"):
        result = render_video(robot, frames, tmp_path / "clip.mp4", fps=30)
    assert result.video_format == "gif" and result.path == tmp_path / "clip.gif"
    assert len(read_gif(result.path)) == 3
    with pytest.raises(RenderError, match="imageio-ffmpeg"):
        render_video(robot, frames, tmp_path / "strict.mp4", fps=30, video_format="mp4")


# -- artifacts -------------------------------------------------------------------------------------------------
def test_render_trajectory_and_rollout(robot: Robot, tmp_path: Path) -> None:
    frames = moving_frames(robot, 8)
    base_pos, base_quat = frames[:, :3], frames[:, [6, 3, 4, 5]]
    joint_pos = frames[:, 7:]
    traj = RobotTrajectory(robot="hoap2", joint_names=robot.joint_names, rate=60.0, base_pos=base_pos,
                           base_quat=base_quat, joint_pos=joint_pos)
    result = render.render_trajectory(robot, traj, tmp_path / "traj.mp4", points=marker_points(frames), max_fps=None)
    assert (result.frames, result.fps) == (8, 60.0)
    assert marker_pixels(read_mp4(result.path)[0]) > 40

    reordered = RobotTrajectory(robot="hoap2", joint_names=robot.joint_names[::-1], rate=60.0, base_pos=base_pos,
                                base_quat=base_quat, joint_pos=joint_pos[:, ::-1])
    again = render.render_trajectory(robot, reordered, tmp_path / "reordered.mp4", max_fps=None)
    assert np.abs(read_mp4(again.path)[-1].astype(int) - read_mp4(result.path)[-1].astype(int)).mean() < 3

    n = len(frames)
    rollout = Rollout(robot="hoap2", backend="mujoco", joint_names=robot.joint_names,
                      time=np.arange(n, dtype=float) / 100,
                      joint_pos=joint_pos, joint_target=joint_pos, base_pos=base_pos, base_quat=base_quat,
                      com=base_pos, zmp=np.zeros((n, 2)), contacts=np.ones((n, 2), bool),
                      support_margin=np.zeros(n), reward=np.zeros(n), fell=False)
    result = render.render_rollout(robot, rollout, tmp_path / "rollout.mp4")
    assert result.stride == 4 and result.fps == pytest.approx(25.0) and result.frames == 2  # 100 Hz -> 25 fps

    other = RobotTrajectory(robot="kid", joint_names=robot.joint_names, rate=60.0, base_pos=base_pos,
                            base_quat=base_quat, joint_pos=joint_pos)
    with pytest.raises(InputError, match="'kid'"):
        render.render_trajectory(robot, other, tmp_path / "x.mp4")


# -- errors ------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("change", "match"), [
    ({"frames": np.zeros((4, 5))}, r"frame 0 has shape \(5,\)"),
    ({"frames": np.zeros(28)}, r"expected \(T, 28\)"),
    ({"frames": []}, "no frames"),
    ({"frames": "nan"}, "non-finite"),
    ({"points": np.zeros((4, 5, 2))}, r"points has shape \(4, 5, 2\); expected \(4, K, 3\)"),
    ({"points": np.zeros((3, 5, 3))}, r"expected \(4, K, 3\)"),
    ({"size": (321, 240)}, "even width and height"),
    ({"size": (8, 8)}, "integers from 16 to 4096"),
    ({"fps": 0}, "positive sample rate"),
    ({"stride": 0}, "stride"),
    ({"point_rgba": (1, 0, 0)}, "point_rgba"),
    ({"video_format": "avi"}, "video_format"),
    ({"camera": render.TrackingCamera(offset=(0.0, 1.0))}, "camera.offset"),  # type: ignore[arg-type]
])
def test_bad_inputs_are_input_errors(robot: Robot, tmp_path: Path, change: dict[str, Any], match: str) -> None:
    frames = moving_frames(robot, 4)
    if isinstance(change.get("frames"), str):
        frames[2, 9] = np.nan
        change = {"frames": frames}
    kw: dict[str, Any] = {"frames": frames, "fps": 30.0, "points": marker_points(frames), **change}
    with pytest.raises(InputError, match=match):
        render_video(robot, kw.pop("frames"), tmp_path / "bad.mp4", **kw)
    assert not any(tmp_path.iterdir()), "nothing may be written for bad input"


def test_unavailable_rendering_says_how_to_enable_it(robot: Robot, tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    none = backend._Probe(None, ("egl in this process: no EGL display", "osmesa in this process: no libOSMesa"))
    monkeypatch.setattr(backend, "_inprocess_probe", lambda: none)
    monkeypatch.setattr(backend, "_child_probe", lambda: none)
    assert render.rendering_available() is False
    with pytest.raises(RenderingUnavailableError, match="MUJOCO_GL=egl") as info:
        render_video(robot, moving_frames(robot, 2), tmp_path / "x.mp4", fps=30)
    assert "libosmesa6" in str(info.value) and "no EGL display" in str(info.value)
    assert isinstance(info.value, SynergyError)


# -- robustness to how and when mujoco was imported -----------------------------------------------------------------
def test_isolated_render_in_a_child_process(robot: Robot, tmp_path: Path) -> None:
    frames = moving_frames(robot, 6)
    result = render_video(robot, frames, tmp_path / "child.mp4", fps=30, points=marker_points(frames), isolate=True)
    assert result.isolated and result.frames == 6
    video = read_mp4(result.path)
    assert len(video) == 6 and marker_pixels(video[0]) > 40
    assert leftovers(tmp_path) == []


CHILD = textwrap.dedent("""
    import json, os, sys
    import numpy as np
    {pre}
    from pipeline import render
    from pipeline.robot import load_robot
    robot = load_robot("hoap2")
    q = np.tile(robot.pose_q("stand"), (3, 1))
    q[:, 9] += [0.0, 0.5, 1.0]
    r = render.render_video(robot, q, sys.argv[1], fps=30, points=q[:, None, :3] + [0.1, 0.0, 0.1])
    print(json.dumps({{"isolated": r.isolated, "frames": r.frames, "backend": r.backend,
                      "MUJOCO_GL": os.environ.get("MUJOCO_GL")}}))
""")


def run_child(pre: str, out: Path, **env: str) -> dict[str, Any]:
    clean = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    clean["PYTHONPATH"] = os.pathsep.join([str(REPO), *filter(None, [clean.get("PYTHONPATH")])])
    proc = subprocess.run([sys.executable, "-c", CHILD.format(pre=pre), str(out)], cwd=REPO, env={**clean, **env},
                          capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    info: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    assert len(read_mp4(out)) == 3
    return info


def test_mujoco_imported_first_without_mujoco_gl(tmp_path: Path) -> None:
    """mujoco bound itself to GLFW (no display here); pipeline.render still renders in-process."""
    info = run_child("import mujoco", tmp_path / "late.mp4")
    assert info["MUJOCO_GL"] is None, "this test needs mujoco imported before MUJOCO_GL is set"
    assert not info["isolated"] and info["frames"] == 3 and info["backend"] in render.BACKENDS


def test_importing_pipeline_render_has_no_side_effects() -> None:
    """Importing the package (and taking its video API) neither sets MUJOCO_GL nor imports mujoco."""
    script = textwrap.dedent("""
        import os, sys
        before = dict(os.environ)
        import pipeline.render
        from pipeline.render import render_video, rendering_available, StickFigure
        print(dict(os.environ) == before, "mujoco" in sys.modules, "MUJOCO_GL" in os.environ)
    """)
    clean = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    clean["PYTHONPATH"] = os.pathsep.join([str(REPO), *filter(None, [clean.get("PYTHONPATH")])])
    proc = subprocess.run([sys.executable, "-c", script], cwd=REPO, env=clean, capture_output=True, text=True,
                          timeout=60, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.split() == ["True", "False", "False"]


def test_choosing_the_backend_before_mujoco_makes_mujoco_headless() -> None:
    """choose_gl_backend() before mujoco loads sets MUJOCO_GL, so even mujoco.Renderer (bound at import) works."""
    script = textwrap.dedent("""
        import os
        from pipeline import render
        assert "MUJOCO_GL" not in os.environ
        chosen = render.choose_gl_backend()
        import mujoco
        model = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size="1"/></worldbody></mujoco>')
        data = mujoco.MjData(model)
        with mujoco.Renderer(model, 16, 16) as renderer:
            renderer.update_scene(data)
            assert renderer.render().shape == (16, 16, 3)
        print(chosen, os.environ["MUJOCO_GL"])
    """)
    clean = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    clean["PYTHONPATH"] = os.pathsep.join([str(REPO), *filter(None, [clean.get("PYTHONPATH")])])
    proc = subprocess.run([sys.executable, "-c", script], cwd=REPO, env=clean, capture_output=True, text=True,
                          timeout=60, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.split() in (["egl", "egl"], ["osmesa", "osmesa"])


def test_choose_gl_backend_keeps_the_users_value_and_a_loaded_mujoco(monkeypatch: pytest.MonkeyPatch) -> None:
    """A MUJOCO_GL the user set wins; once mujoco is imported the choice is left alone (it would not matter)."""
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    assert render.choose_gl_backend() == "osmesa"
    monkeypatch.delenv("MUJOCO_GL")
    import mujoco  # noqa: F401  (the choice is made at mujoco's import)

    assert render.choose_gl_backend() is None and "MUJOCO_GL" not in os.environ


def test_pyopengl_bound_to_another_platform_falls_back_to_a_child(tmp_path: Path) -> None:
    """No in-process context can be made (PyOpenGL is set to GLX): the video is rendered by a child process."""
    info = run_child("import mujoco", tmp_path / "fallback.mp4", PYOPENGL_PLATFORM="glx")
    assert info["isolated"] and info["frames"] == 3
