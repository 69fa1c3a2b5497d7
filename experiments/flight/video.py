"""Frames rendered headless (PyBullet's TinyRenderer) saved as GIF (Pillow) or MP4 (ffmpeg)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np

from experiments.errors import UserError

FORMATS = (".gif", ".mp4")


def check_video_path(path: str) -> None:
    """Fail before flying when the file cannot be written in its format."""
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise UserError(f"--video {path}: unknown format {suffix!r} (expected .gif or .mp4)")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise UserError(f"--video {path}: MP4 needs ffmpeg on PATH; save as .gif instead")
    parent = Path(path).resolve().parent
    if not parent.is_dir():
        raise UserError(f"--video {path}: folder {parent} does not exist")


def save_video(frames: list[np.ndarray], path: str, fps: int) -> None:
    if not frames:
        raise UserError(f"--video {path}: no frames were rendered")
    if Path(path).suffix.lower() == ".gif":
        from PIL import Image

        images = [Image.fromarray(f) for f in frames]
        images[0].save(path, save_all=True, append_images=images[1:],
                       duration=int(round(1000 / fps)), loop=0, optimize=False)
        return
    h, w = frames[0].shape[:2]
    cmd = ["ffmpeg", "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24",
           "-s", f"{w}x{h}", "-r", str(fps), "-i", "-", "-pix_fmt", "yuv420p", path]
    subprocess.run(cmd, input=b"".join(f.tobytes() for f in frames), check=True)
