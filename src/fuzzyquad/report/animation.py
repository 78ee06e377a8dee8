"""The walk as an animation (paper Figs 10 and 17): a side view and a 3-D view with the left
and right legs apart; the moment a run fails drawn in red. GIF by Pillow, MP4 when ffmpeg
is on the PATH (``fuzzyquad animate RESULT``)."""

from __future__ import annotations

import math
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from .._files import atomic_path, write_atomic
from ..errors import InputError
from ..model.kinematics import points
from ..params import robot_from_dict
from .figures import LEG_COLORS, _plt

__all__ = ["animate", "frame_indices", "check_fps", "MAX_FPS"]

#: Most frames per simulated second of an animation or a viewer. A GIF stores each frame's
#: delay in hundredths of a second, so a faster animation cannot play at the rate asked for,
#: and at the default 1 ms control sample 100 frames per second already draw every tenth sample.
MAX_FPS = 100.0

#: Lateral position (m) of each leg in the 3-D view: left legs A, C at +0.25, right B, D at -0.25.
_SIDE = {"A": 0.25, "B": -0.25, "C": 0.25, "D": -0.25}
_HIPS = {"A": "rear_hip", "B": "rear_hip", "C": "front_hip", "D": "front_hip"}


def check_fps(fps, where: str = "fps") -> float:
    """``fps`` as a float; an :class:`~fuzzyquad.errors.InputError` naming ``where`` unless it
    is a finite number of frames per simulated second in (0, :data:`MAX_FPS`]."""
    if isinstance(fps, bool) or not isinstance(fps, (int, float, np.integer, np.floating)):
        raise InputError(f"{where}: expected a number of frames per simulated second, got {fps!r}")
    if not (math.isfinite(fps) and 0 < fps <= MAX_FPS):
        raise InputError(
            f"{where}: expected frames per simulated second above 0 and at most {MAX_FPS:g} "
            f"(a GIF's frame delays are hundredths of a second), got {fps!r}"
        )
    return float(fps)


def frame_indices(result, fps: float) -> np.ndarray:
    """Sample indices of the frames at ``fps`` frames per simulated second (the last included)."""
    fps = check_fps(fps)
    dt = (
        float(np.median(np.diff(result.t)))
        if result.t.size > 1
        else result.meta.get("sample_time", 1e-3)
    )
    step = max(1, int(round(1.0 / (fps * dt))))
    idx = np.arange(0, result.t.size, step)
    return idx if idx[-1] == result.t.size - 1 else np.append(idx, result.t.size - 1)


class _Scene:
    """The animation's figure with its axes and lines, made once; :func:`_draw` moves the
    lines to a frame's pose (clearing and rebuilding the axes for each frame, the 3-D ones
    above all, cost about twice as much as drawing them)."""

    def __init__(self, fig, robot, result):
        self.robot, self.result = robot, result
        self.com_x = result.center_of_mass()[:, 0]
        self.side = fig.add_subplot(1, 2, 1)
        self.d3 = fig.add_subplot(1, 2, 2, projection="3d")
        (self.body,) = self.side.plot([], [], color="tab:purple", lw=4)
        self.legs, self.legs_3d = {}, {}
        for leg in "ABCD":
            (self.legs[leg],) = self.side.plot(
                [], [], color=LEG_COLORS[leg], lw=2.5, marker="o", ms=3
            )
            (self.legs_3d[leg],) = self.d3.plot([], [], [], color=LEG_COLORS[leg], lw=2.5)
        self.body_3d = [
            self.d3.plot([], [], [], color="tab:purple", lw=3)[0] for _ in (0.25, -0.25)
        ]
        self.side.axhline(0, color="k", lw=1)
        self.side.set_ylim(-0.1, 1.6)
        self.side.set_aspect("equal")
        self.d3.set_ylim(-0.8, 0.8)
        self.d3.set_zlim(0, 1.4)
        self.d3.set_xlabel("x")
        self.d3.set_zlabel("y")
        self.d3.set_title("3-D view, left and right legs apart (paper Figs 10, 17)", fontsize=9)


def _draw(scene, k, failed_frame):
    """Move ``scene``'s lines to sample ``k``; the frame a run failed at in red."""
    result, red = scene.result, failed_frame
    p = points(scene.robot, result.q[k])
    cx = scene.com_x[k]
    hips_x = [p["rear_hip"][0], p["front_hip"][0]]
    hips_y = [p["rear_hip"][1], p["front_hip"][1]]
    scene.body.set_data(hips_x, hips_y)
    scene.body.set_color("red" if red else "tab:purple")
    for m, leg in enumerate("ABCD"):
        hip = p[_HIPS[leg]]
        xs = [hip[0], p["knee"][m, 0], p["foot"][m, 0]]
        ys = [hip[1], p["knee"][m, 1], p["foot"][m, 1]]
        color = "red" if red else LEG_COLORS[leg]
        scene.legs[leg].set_data(xs, ys)
        scene.legs_3d[leg].set_data_3d(xs, [_SIDE[leg]] * 3, ys)
        for line in (scene.legs[leg], scene.legs_3d[leg]):
            line.set_color(color)
    for line, y in zip(scene.body_3d, (0.25, -0.25)):
        line.set_data_3d(hips_x, [y, y], hips_y)
        line.set_color("red" if red else "tab:purple")
    scene.side.set_xlim(cx - 1.5, cx + 1.5)
    scene.side.set_title(
        f"t = {result.t[k]:.2f} s" + ("  FAILED: " + result.status if red else ""),
        fontsize=10,
        color="red" if red else "k",
    )
    scene.d3.set_xlim(cx - 1.2, cx + 1.2)


def animate(result, path, *, fps: float = 10.0, mp4: bool = True) -> list[Path]:
    """Write ``path`` (a .gif) and, with ffmpeg present and ``mp4``, the same as .mp4.

    Returns the files written. One frame per ``1 / fps`` s of simulated time, played at
    ``fps`` frames per second (real time); ``fps`` is above 0 and at most :data:`MAX_FPS`
    = 100 (an :class:`~fuzzyquad.errors.InputError` otherwise, before anything is drawn).
    """
    fps = check_fps(fps)
    from PIL import Image

    plt = _plt()
    robot = robot_from_dict(result.meta["plant"], source="result")
    path = Path(path).with_suffix(".gif")
    path.parent.mkdir(parents=True, exist_ok=True)
    idx = frame_indices(result, fps)
    fig = plt.figure(figsize=(9, 3.6), dpi=70)
    scene = _Scene(fig, robot, result)
    images = []
    for j, k in enumerate(idx):
        _draw(scene, k, failed_frame=(not result.ok and j == len(idx) - 1))
        fig.canvas.draw()
        images.append(
            Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[..., :3]).convert(
                "P",
                palette=Image.ADAPTIVE,  # type: ignore[attr-defined]  # Pillow sets it at run time
            )
        )
    plt.close(fig)
    write_atomic(
        path,
        lambda fh: images[0].save(
            fh,
            format="GIF",
            save_all=True,
            append_images=images[1:],
            duration=int(1000 / fps),
            loop=0,
        ),
    )
    written = [path]
    ffmpeg = shutil.which("ffmpeg")
    if mp4 and ffmpeg:
        mp4_path = path.with_suffix(".mp4")
        with tempfile.TemporaryDirectory() as tmp:
            for j, im in enumerate(images):
                im.convert("RGB").save(Path(tmp) / f"f{j:05d}.png")
            # "-f mp4": the temporary name ends in .tmp, from which ffmpeg cannot tell the format
            with atomic_path(mp4_path) as out:
                subprocess.run(
                    [
                        ffmpeg,
                        "-y",
                        "-loglevel",
                        "error",
                        "-framerate",
                        str(fps),
                        "-i",
                        str(Path(tmp) / "f%05d.png"),
                        "-pix_fmt",
                        "yuv420p",
                        "-vf",
                        "pad=ceil(iw/2)*2:ceil(ih/2)*2",
                        "-f",
                        "mp4",
                        str(out),
                    ],
                    check=True,
                )
        written.append(mp4_path)
    return written
