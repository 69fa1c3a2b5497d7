"""Frames rendered headless (PyBullet's TinyRenderer) saved as GIF (Pillow) or MP4 (imageio).

MP4 goes through `imageio` with the ffmpeg binary that the `imageio-ffmpeg` wheel ships, so no
system ffmpeg is needed. H.264 in yuv420p wants even frame sizes: odd ones are padded by one
edge row or column rather than rescaled.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from planners.errors import InputError

FORMATS = (".gif", ".mp4")
MP4_PACKAGES = "imageio and imageio-ffmpeg"


def _mp4_backend_missing() -> str:
    """Why MP4 cannot be written here ("" when it can)."""
    try:
        import imageio  # noqa: F401
        import imageio_ffmpeg
    except ImportError as exc:
        return f"MP4 needs the {MP4_PACKAGES} packages ({exc.name} is not installed)"
    try:
        imageio_ffmpeg.get_ffmpeg_exe()
    except RuntimeError as exc:  # the wheel's binary is missing and none on PATH
        return f"MP4 needs an ffmpeg binary: {exc}"
    return ""


def check_video_path(path: str) -> None:
    """Fail before flying when the file cannot be written in its format."""
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise InputError(f"--video {path}: unknown format {suffix!r} (expected .gif or .mp4)")
    if suffix == ".mp4":
        missing = _mp4_backend_missing()
        if missing:
            raise InputError(f"--video {path}: {missing}; save as .gif instead")
    parent = Path(path).resolve().parent
    if not parent.is_dir():
        raise InputError(f"--video {path}: folder {parent} does not exist")


def _even(frame: np.ndarray) -> np.ndarray:
    h, w = frame.shape[:2]
    return np.pad(frame, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")


def save_video(frames: list[np.ndarray], path: str, fps: int) -> None:
    """Encode through a temp file beside `path` (renamed over it when complete)."""
    from experiments.outputs import write_with

    if not frames:
        raise InputError(f"--video {path}: no frames were rendered")
    write_with(path, lambda tmp: _encode(frames, tmp, fps), label=f"--video {path}")


def _encode(frames: list[np.ndarray], path: Path, fps: int) -> None:
    if path.suffix.lower() == ".gif":
        from PIL import Image

        images = [Image.fromarray(f) for f in frames]
        images[0].save(
            path,
            format="GIF",
            save_all=True,
            append_images=images[1:],
            duration=int(round(1000 / fps)),
            loop=0,
            optimize=False,
        )
        return
    import imageio.v2 as imageio

    # macro_block_size=1: keep the frame size (only made even above), no rescaling
    with imageio.get_writer(
        str(path),
        format="FFMPEG",
        mode="I",
        fps=fps,
        codec="libx264",
        pixelformat="yuv420p",
        macro_block_size=1,
        ffmpeg_log_level="error",
    ) as writer:
        for f in frames:
            writer.append_data(_even(np.ascontiguousarray(f, dtype=np.uint8)))
