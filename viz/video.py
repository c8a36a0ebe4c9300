"""MP4 from rendered frames: each frame gets a caption drawn on it (the tracking error), then PyAV
(FFmpeg's libraries) encodes it with H.264. Reads frames only; the rendering is the caller's."""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable
from fractions import Fraction
from pathlib import Path

import numpy as np

from fosc_mj import outputs
from fosc_mj.errors import ConfigError

SUFFIXES = (".mp4",)
CODEC = "libx264"  # in PyAV's wheels; yuv420p plays in every browser and player
# x264's "veryfast" preset: a third of "medium"'s encoding time per frame, and flat-coloured carts
# on a dark ground compress as well either way
PRESET = "veryfast"


def check_path(path: str | Path) -> Path:
    """`path` if it names an .mp4 file, else a one-line error."""
    path = Path(path)
    if path.suffix.lower() not in SUFFIXES:
        raise ConfigError(f"--video {str(path)!r} is invalid; allowed: a path ending in .mp4")
    return path


@functools.lru_cache(maxsize=4)
def _font(size: int):
    """PIL's default font at `size` px: loaded once, not for every frame (a third of a frame's cost)."""
    from PIL import ImageFont

    return ImageFont.load_default(size=size)


def caption(frame: np.ndarray, lines: list[str]) -> np.ndarray:
    """`frame` (h, w, 3) uint8 with `lines` written in its top-left corner on a dark band."""
    from PIL import Image, ImageDraw

    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    font = _font(max(12, frame.shape[0] // 24))
    y = 6
    for line in lines:
        left, top, right, bottom = draw.textbbox((8, y), line, font=font)
        draw.rectangle((left - 4, top - 2, right + 4, bottom + 2), fill=(0, 0, 0))
        draw.text((8, y), line, fill=(255, 255, 255), font=font)
        y = bottom + 6
    return np.asarray(image)


def write(
    path: str | Path,
    frames: Iterable[tuple[np.ndarray, list[str]]],
    rate_hz: float,
    progress: Callable[[int], None] | None = None,
) -> Path:
    """Encode (frame, caption lines) pairs at `rate_hz` to the MP4 `path`, written whole or not at
    all; `progress(frames so far)` after each frame. Ctrl-C ends the video at the last whole frame:
    the file is finished and moved into place with the frames so far, then KeyboardInterrupt goes on
    (its message says how many frames the file holds)."""
    import av

    path = check_path(path)
    written = 0
    interrupted = False
    with outputs.atomic(path, label="video") as tmp:
        with av.open(str(tmp), mode="w", format="mp4") as container:
            stream = None
            try:
                for frame, lines in frames:
                    if stream is None:
                        stream = container.add_stream(CODEC, rate=Fraction(rate_hz).limit_denominator(1000))
                        stream.height, stream.width = (frame.shape[0] // 2) * 2, (frame.shape[1] // 2) * 2
                        stream.pix_fmt = "yuv420p"
                        stream.options = {"preset": PRESET}
                    image = caption(np.ascontiguousarray(frame[: stream.height, : stream.width]), lines)
                    for packet in stream.encode(av.VideoFrame.from_ndarray(image, format="rgb24")):
                        container.mux(packet)
                    written += 1
                    if progress is not None:
                        progress(written)
            except KeyboardInterrupt:
                interrupted = True
            if stream is None:
                if interrupted:
                    raise KeyboardInterrupt("the video had no frame yet")
                raise ConfigError(f"--video {str(path)!r}: the run has no samples to show; allowed: a run of > 0 s")
            for packet in stream.encode():
                container.mux(packet)
    if interrupted:
        raise KeyboardInterrupt(f"the video {str(path)!r} holds the first {written} frames")
    return path


def read_frames(path: str | Path) -> list[np.ndarray]:
    """Every frame of a video, decoded (for checks: the file decodes, its frames change)."""
    import av

    with av.open(str(path)) as container:
        return [frame.to_ndarray(format="rgb24") for frame in container.decode(video=0)]
