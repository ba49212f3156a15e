"""Animations: a looping GIF from PNG frames (pillow), written atomically."""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Sequence

from ..errors import ConfigError, check_range
from ..io.atomic import write_bytes_atomic

__all__ = ["make_gif"]


def make_gif(frame_paths: Sequence[str | os.PathLike | bytes], path: str | os.PathLike,
             duration_s: float = 0.15, loop: int = 0, hold_last_s: float = 1.0) -> Path:
    """Write an animated GIF of the frames ``frame_paths`` (in order) to ``path``.

    frame_paths : PNG files, or PNG images as bytes (frames drawn in memory).
    duration_s : display time of each frame in seconds (> 0; GIF resolution is 0.01 s).
    loop : number of repetitions, 0 for forever.
    hold_last_s : extra time on the last frame, so the final shape can be seen (>= 0).

    Frames of different sizes are centred on a white canvas of the largest size (never
    stretched). Each frame gets its own adaptive 256-colour palette.
    """
    from PIL import Image  # noqa: PLC0415

    frames = [p if isinstance(p, bytes) else Path(p) for p in frame_paths]
    if not frames:
        raise ConfigError("frame_paths", "need at least one frame")
    duration = check_range("duration_s", duration_s, 0.0, None)
    hold = check_range("hold_last_s", hold_last_s, 0.0, None, low_inclusive=True)
    if int(loop) < 0:
        raise ConfigError("loop", f"{loop} is outside the allowed range [0, inf)")
    loaded = []
    for frame in frames:
        if not isinstance(frame, bytes) and not frame.is_file():
            raise ConfigError("frame_paths", f"no such frame: {frame}")
        with Image.open(io.BytesIO(frame) if isinstance(frame, bytes) else frame) as im:
            loaded.append(im.convert("RGB"))
    size = (max(im.width for im in loaded), max(im.height for im in loaded))
    images = []
    for rgb in loaded:
        if rgb.size != size:
            canvas = Image.new("RGB", size, "white")
            canvas.paste(rgb, ((size[0] - rgb.width) // 2, (size[1] - rgb.height) // 2))
            rgb = canvas
        images.append(rgb.quantize(colors=256, method=Image.Quantize.MEDIANCUT,
                                   dither=Image.Dither.NONE))
    durations = [max(10, int(round(1000 * duration)))] * len(images)
    durations[-1] += int(round(1000 * hold))
    buffer = io.BytesIO()
    images[0].save(buffer, format="GIF", save_all=True, append_images=images[1:],
                   duration=durations, loop=int(loop), disposal=1, optimize=False)
    return write_bytes_atomic(path, buffer.getvalue())
