"""Headless video of the sim: a camera following the group, ER_TINY_RENDERER frames, MP4 or GIF.

Where it sits: after each tick the loop calls ``Recording`` (as its ``on_tick``), which
takes a frame whenever the next frame time (k / fps) has been reached, so a video runs
at its own frame rate, below the control rate, and its k-th frame shows simulated time
k / fps. Each pedestrian's agent preset is written above its head, so a viewer knows
who is sad and who is happy. MP4 goes through imageio-ffmpeg (which ships its own
ffmpeg); GIF through Pillow, without ffmpeg. On an interactive terminal a progress bar
shows frames written and the speed against real time.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import TextIO

import numpy as np

from runtime.base.errors import InputError
from runtime.output.progress import ProgressLine

from .scene import Camera

FORMATS = (".mp4", ".gif")
_LABEL_HEIGHT_M = 1.95 # label anchor above the root's ground point
_PERSON_M = 1.8        # height the camera keeps in view


def parse_size(text: str) -> tuple[int, int]:
    """``"640x480"`` -> (640, 480); InputError for anything else."""
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise InputError(f"--render-size {text!r}: expected WIDTHxHEIGHT in pixels, e.g. 640x480") from None
    if not (16 <= width <= 4096 and 16 <= height <= 4096):
        raise InputError(f"--render-size {text!r}: each side must be 16..4096 pixels")
    return width, height


def check_path(path: str | Path, size_px: tuple[int, int]) -> Path:
    """The video path, checked before anything runs: a known suffix, and even sides for MP4 (yuv420p)."""
    path = Path(path)
    if path.suffix.lower() not in FORMATS:
        raise InputError(f"--render {path}: the file must end in {' or '.join(FORMATS)}")
    if path.suffix.lower() == ".mp4" and (size_px[0] % 2 or size_px[1] % 2):
        raise InputError(f"--render-size {size_px[0]}x{size_px[1]}: MP4 needs even width and height")
    return path


class FollowCamera:
    """Where the camera is: it eases after the followed pedestrians, as far back as needed to hold them."""

    def __init__(self, camera: Camera, size_px: tuple[int, int]) -> None:
        self.camera, self.size_px = camera, size_px
        self.aspect = size_px[0] / size_px[1]
        self.target_m: np.ndarray | None = None
        self.distance_m = camera.distance_m[0]
        # The farthest a person may be from the eye and still stand min_figure_px tall in the frame.
        tan_half_v = math.tan(math.radians(camera.fov_deg) / 2)
        self.figure_distance_m = (size_px[1] * _PERSON_M / (2 * tan_half_v * camera.min_figure_px)
                                  if camera.min_figure_px else math.inf)

    def update(self, roots_m: np.ndarray, headings_rad: np.ndarray, dt_s: float, focus: int | None = None) -> None:
        """roots_m: (n, 3) pedestrians' positions, headings_rad: (n,); dt_s since the last update; focus: the
        pedestrian kept in the middle of the shot (None: the middle of the followed ones)."""
        cam = self.camera
        chosen = np.ones(len(roots_m), dtype=bool)
        if cam.follow_heading_rad is not None:
            chosen = np.cos(headings_rad - cam.follow_heading_rad) > 0.0
            if not chosen.any():
                chosen[:] = True
        xy = roots_m[chosen, :2]
        middle = roots_m[focus, :2] if focus is not None else (xy.min(axis=0) + xy.max(axis=0)) / 2
        centre = np.array([*middle, cam.target_height_m])
        right = np.array([-math.sin(cam.azimuth_rad), math.cos(cam.azimuth_rad)])
        toward = np.array([math.cos(cam.azimuth_rad), math.sin(cam.azimuth_rad)]) * math.cos(cam.elevation_rad)
        half_v = math.radians(cam.fov_deg) / 2
        half_h = math.atan(math.tan(half_v) * self.aspect)
        # Each pedestrian in view with the margin beside it, nearer ones (seen obliquely) counted at their depth.
        offset = xy - centre[:2]
        needed = max(float(np.max((np.abs(offset @ right) + cam.margin_m) / math.tan(half_h) + offset @ toward)),
                     (_PERSON_M / 2 + cam.margin_m) / math.tan(half_v))
        # No farther than keeps the farthest followed pedestrian min_figure_px tall (its depth is the distance
        # less its offset toward the eye).
        farthest = self.figure_distance_m + float(np.min(offset @ toward))
        distance = float(np.clip(needed, cam.distance_m[0], max(min(farthest, cam.distance_m[1]), cam.distance_m[0])))
        if self.target_m is None or cam.smoothing_s <= 0:
            self.target_m, self.distance_m = centre, distance
        else:
            keep = math.exp(-dt_s / cam.smoothing_s)
            self.target_m = centre + keep * (self.target_m - centre)
            self.distance_m = distance + keep * (self.distance_m - distance)

    def matrices(self) -> tuple[list[float], list[float]]:
        """pybullet view and projection matrices (column-major 4x4 as lists)."""
        import pybullet as pb

        cam = self.camera
        direction = np.array([math.cos(cam.elevation_rad) * math.cos(cam.azimuth_rad),
                              math.cos(cam.elevation_rad) * math.sin(cam.azimuth_rad), math.sin(cam.elevation_rad)])
        eye = self.target_m + self.distance_m * direction
        view = pb.computeViewMatrix(eye.tolist(), self.target_m.tolist(), [0.0, 0.0, 1.0])
        projection = pb.computeProjectionMatrixFOV(cam.fov_deg, self.aspect, 0.1, 200.0)
        return list(view), list(projection)


class Renderer:
    """Frames of one sim backend's world: (height, width, 3) uint8 RGB."""

    def __init__(self, backend: object, size_px: tuple[int, int] | None = None,
                 labels: list[str] | None = None, follow: int | None = None) -> None:
        """labels: per agent (read each frame: a crowd's newcomer shows its own); follow: the pedestrian the
        camera keeps in the middle (None: the middle of those the scene's camera follows)."""
        self.backend, self.follow = backend, follow
        self.size_px = size_px or backend.scene.camera.size_px  # type: ignore[attr-defined]
        self.camera = FollowCamera(backend.scene.camera, self.size_px)  # type: ignore[attr-defined]
        self.labels = labels
        self.placed: list[tuple[float, float, float, float] | None] = []  # the last frame's label boxes
        self._font = None

    def frame(self, dt_s: float = 0.0) -> np.ndarray:
        """Render the world now, the camera eased by dt_s toward the group."""
        import pybullet as pb

        b = self.backend
        roots, headings = b.roots_m(), b.headings_rad()  # type: ignore[attr-defined]
        self.camera.update(roots, headings, dt_s, self.follow)
        view, projection = self.camera.matrices()
        width, height = self.size_px
        _, _, rgba, _, _ = pb.getCameraImage(width, height, view, projection, renderer=pb.ER_TINY_RENDERER,
                                             lightDirection=[-3.0, -5.0, 8.0], shadow=0,
                                             flags=pb.ER_NO_SEGMENTATION_MASK,
                                             physicsClientId=b.client)  # type: ignore[attr-defined]
        image = np.reshape(np.asarray(rgba, dtype=np.uint8), (height, width, 4))[:, :, :3]
        if self.labels:
            image = self._label(image, roots, view, projection)
        return image

    def _label(self, image: np.ndarray, roots_m: np.ndarray, view: list[float], projection: list[float]) -> np.ndarray:
        """Write each agent's preset above its head (projected with the camera's own matrices)."""
        from PIL import Image, ImageDraw, ImageFont

        height, width = image.shape[:2]
        if self._font is None:
            self._font = ImageFont.load_default(size=max(10, height // 34))
        points = np.column_stack([roots_m[:, :2], np.full(len(roots_m), _LABEL_HEIGHT_M), np.ones(len(roots_m))])
        clip = points @ (np.array(view).reshape(4, 4) @ np.array(projection).reshape(4, 4))
        picture = Image.fromarray(image)
        draw = ImageDraw.Draw(picture)
        wanted = []  # (depth, anchor u, v, text) of labels whose anchor is in view, nearest first
        for k, (x, y, _, w) in enumerate(clip):
            if w <= 0:
                continue  # behind the camera
            u, v = (x / w + 1) / 2 * width, (1 - y / w) / 2 * height
            if 0 <= u < width and 0 <= v < height:
                wanted.append((w, u, v, self.labels[k % len(self.labels)]))
        wanted.sort()
        texts = [t for *_, t in wanted]
        sizes = [draw.textbbox((0, 0), t, font=self._font, anchor="mb", stroke_width=2) for t in texts]
        self.placed = place_labels([(u, v) for _, u, v, _ in wanted], sizes)
        for text, box, size in zip(texts, self.placed, sizes):
            if box is not None:  # drawn at the anchor its box was placed for
                draw.text((box[0] - size[0], box[3] - size[3]), text, fill=(20, 20, 20), font=self._font,
                          anchor="mb", stroke_width=2, stroke_fill=(250, 250, 250))
        return np.asarray(picture)


def place_labels(anchors_px: list[tuple[float, float]], sizes: list[tuple[float, float, float, float]],
                 tries: int = 4) -> list[tuple[float, float, float, float] | None]:
    """Boxes (left, top, right, bottom) for labels over their anchors, in the order given (the nearest
    first): a label that would overlap one already placed moves up a line at a time, at most ``tries``
    lines, and is left out (None) if it still overlaps. No two placed boxes overlap.

    sizes: each label's box about its anchor (PIL's ``textbbox`` at (0, 0) with anchor "mb")."""
    placed: list[tuple[float, float, float, float]] = []
    out: list[tuple[float, float, float, float] | None] = []
    for (u, v), (left, top, right, bottom) in zip(anchors_px, sizes):
        line = bottom - top
        for step in range(tries + 1):
            box = (u + left, v + top - step * line, u + right, v + bottom - step * line)
            if not any(box[0] < b[2] and b[0] < box[2] and box[1] < b[3] and b[1] < box[3] for b in placed):
                placed.append(box)
                out.append(box)
                break
        else:
            out.append(None)
    return out


class VideoWriter:
    """Frames to an MP4 (imageio-ffmpeg) or a GIF (Pillow). Any failure to write is an InputError naming the file."""

    def __init__(self, path: str | Path, fps: float) -> None:
        import imageio.v2 as imageio

        self.path = Path(path)
        self.frames = 0
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            if self.path.suffix.lower() == ".gif":  # GIF stores frame times in hundredths of a second
                self._writer = imageio.get_writer(self.path, mode="I", duration=1000.0 / fps, loop=0)
            else:
                self._writer = imageio.get_writer(self.path, fps=fps, codec="libx264", quality=7,
                                                  pixelformat="yuv420p", macro_block_size=1)
        except OSError as exc:
            raise self._cannot(exc) from None

    def _cannot(self, exc: OSError | str) -> InputError:
        reason = exc.strerror or exc if isinstance(exc, OSError) else exc
        return InputError(f"cannot write the video to {self.path}: {reason} (give another --render path)")

    def append(self, frame: np.ndarray) -> None:
        try:
            self._writer.append_data(frame)
        except OSError as exc:  # ffmpeg gone (its output could not be written): a broken pipe
            raise self._cannot(exc) from None
        self.frames += 1

    def close(self) -> None:
        """Finish the file; ffmpeg failing at the end leaves no file, which is an error too."""
        if self._writer is None:
            return
        writer, self._writer = self._writer, None
        try:
            writer.close()
        except OSError as exc:
            raise self._cannot(exc) from None
        if self.frames and not (self.path.is_file() and self.path.stat().st_size):
            raise self._cannot("the encoder wrote nothing")


class Recording:
    """The loop's ``on_tick`` while rendering: frames at k / fps of simulated time, and a progress bar."""

    def __init__(self, backend: object, path: str | Path, seconds: float, size_px: tuple[int, int] | None = None,
                 labels: list[str] | None = None, stream: TextIO = sys.stderr, follow: int | None = None) -> None:
        self.renderer = Renderer(backend, size_px, labels, follow)
        self.fps = backend.scene.camera.fps  # type: ignore[attr-defined]
        self.video = VideoWriter(path, self.fps)
        self.total = int(math.floor(seconds * self.fps + 1e-9))
        self.seconds, self.line = seconds, ProgressLine(stream)
        self._last_frame_s = 0.0

    @property
    def frames(self) -> int:
        return self.video.frames

    def __call__(self, rt: object) -> None:
        t_s = rt.t_s  # type: ignore[attr-defined]
        while self.frames < self.total and (self.frames + 1) / self.fps <= t_s + 1e-9:
            self.video.append(self.renderer.frame(t_s - self._last_frame_s))
            self._last_frame_s = t_s
        if self.line.due():
            done = self.frames / max(self.total, 1)
            filled = int(round(30 * done))
            self.line.show(f"  rendering {self.video.path.name} [{'#' * filled}{'-' * (30 - filled)}] "
                           f"{100 * done:3.0f}%  {self.frames}/{self.total} frames  {t_s:.1f}/{self.seconds:g} s  "
                           f"{self.line.speed(t_s):.1f}x real time")

    def done(self) -> None:
        """Clear the progress bar and finish the file."""
        self.line.clear()
        self.video.close()
