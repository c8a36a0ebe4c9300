"""The carts of a finished run, rendered offscreen by MuJoCo at the recording's 50 Hz.

The recorded states are replayed into the scenario's own model (built as the run built it): qpos of
each cart from the buffers, then the kinematics; nothing is simulated again, so every frame shows
exactly the state the run computed. Without a display the OpenGL context is EGL's, else OSMesa's
(`gl_backend`; MUJOCO_GL overrides).
"""

from __future__ import annotations

import ctypes.util
import os
from collections.abc import Iterator

import numpy as np

from fosc_mj.errors import ConfigError

RATE_HZ = 50.0  # the recording's scene rate (viz.recording.SCENE_RATE_HZ)
SIZE_PX = (640, 360)
CAMERA = "side_view"
MARKER_RGBA = np.array([1.0, 0.85, 0.1, 1.0], dtype=np.float32)  # y_d: yellow, beside the blue and orange carts
MARKER_HALF_HEIGHT_M = 0.05
# what the colours are, on every frame
LEGEND = "blue: cart 1 (free mass, y1)   orange: cart 2 (motor, y2)   yellow post: y_d"


GL_OFF = ("disable", "disabled", "off", "false", "0")  # MUJOCO_GL values that name no backend


def gl_backend() -> str:
    """MUJOCO_GL if it names a backend; else glfw with a display, EGL or OSMesa (whichever library
    exists) without. MUJOCO_GL=disable (what fosc_mj.env sets for dm_control when nothing was set)
    turns MuJoCo's own renderer off, not a video's: it chooses as unset does."""
    choice = os.environ.get("MUJOCO_GL", "").strip().lower()
    if choice and choice not in GL_OFF:
        return choice
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return "glfw"
    for backend, library in (("egl", "EGL"), ("osmesa", "OSMesa")):
        if ctypes.util.find_library(library):
            return backend
    return "egl"


def gl_context(width: int, height: int):
    """An OpenGL context for offscreen rendering, made current. MuJoCo chose its own backend when it
    was imported (from MUJOCO_GL, glfw by default, which needs a display); without a display the
    EGL or OSMesa context is built here instead, whatever was chosen then."""
    backend = gl_backend()
    if backend == "egl":
        from mujoco.egl import GLContext
    elif backend == "osmesa":
        from mujoco.osmesa import GLContext
    else:
        from mujoco.glfw import GLContext
    context = GLContext(width, height)
    context.make_current()
    return context


class OffscreenRenderer:
    """MuJoCo's offscreen rendering (what `mujoco.Renderer` does) on the context of `gl_context`."""

    def __init__(self, model, width: int, height: int, camera: str = CAMERA):
        import mujoco

        self._mujoco, self.model = mujoco, model
        self.width, self.height = width, height
        self.context = gl_context(width, height)
        self.scene = mujoco.MjvScene(model, maxgeom=1000)
        self.option = mujoco.MjvOption()
        self.camera = mujoco.MjvCamera()
        camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if camera_id >= 0:
            self.camera.type, self.camera.fixedcamid = mujoco.mjtCamera.mjCAMERA_FIXED, camera_id
        else:
            mujoco.mjv_defaultFreeCamera(model, self.camera)
        self.mjr = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.mjr)
        self.rect = mujoco.MjrRect(0, 0, width, height)
        self.pixels = np.empty((height, width, 3), dtype=np.uint8)
        # no shadows: on a software OpenGL (Mesa's llvmpipe, what EGL gives a machine without a GPU)
        # their extra passes cost 8x the frame (12 against 97 frames/s at 640 x 360), and a side view
        # of carts on a rail shows nothing by them
        self.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        self.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0

    def render(self, data, marker_m: tuple[float, float, float] | None = None) -> np.ndarray:
        """The image (h, w, 3) uint8 of `data`'s pose, top row first; `marker_m` (a world point) adds
        a thin yellow post there (the reference y_d)."""
        mujoco = self._mujoco
        mujoco.mjv_updateScene(self.model, data, self.option, None, self.camera, mujoco.mjtCatBit.mjCAT_ALL, self.scene)
        if marker_m is not None and self.scene.ngeom < self.scene.maxgeom:
            post = self.scene.geoms[self.scene.ngeom]
            size = np.array([0.002, 0.04, MARKER_HALF_HEIGHT_M])
            where, upright = np.asarray(marker_m, float), np.eye(3).ravel()
            mujoco.mjv_initGeom(post, mujoco.mjtGeom.mjGEOM_BOX, size, where, upright, MARKER_RGBA)
            self.scene.ngeom += 1
        mujoco.mjr_render(self.rect, self.scene, self.mjr)
        mujoco.mjr_readPixels(self.pixels, None, self.rect, self.mjr)
        return np.flipud(self.pixels).copy()

    def close(self) -> None:
        self.mjr.free()
        self.context.free()


def frames(scenario, result, *, label: str = "", size_px: tuple[int, int] = SIZE_PX) -> Iterator[tuple]:
    """(image (h, w, 3) uint8, caption lines) every 1/RATE_HZ s of `result`: the carts, the time and
    the tracking error z1 = y1 - y_d in mm."""
    import mujoco

    from fosc_mj.plant.builder import build_plant

    plant = build_plant(scenario)
    model, data = plant.model, plant.data
    q1, _, q2, _ = plant.state_index
    width, height = size_px
    try:
        renderer = OffscreenRenderer(model, width, height)
    except Exception as exc:  # no OpenGL context: no EGL/OSMesa library, or no driver for it
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise ConfigError(
            f"--video cannot render ({reason}; OpenGL backend {gl_backend()}); allowed: a machine with EGL or "
            "OSMesa (Debian: apt-get install libegl1 or libosmesa6; MUJOCO_GL=egl or osmesa picks one)"
        ) from None
    stride = frame_stride(result)
    error_mm = 1e3 * result.tracking_error_m
    cart1 = model.jnt_bodyid[int(np.flatnonzero(model.jnt_qposadr == q1)[0])]
    try:
        for i in range(0, result.samples, stride):
            data.qpos[q1], data.qpos[q2] = result.x[i, 0], result.x[i, 2]
            mujoco.mj_kinematics(model, data)
            # where cart 1 would stand at y_d, its post raised to the carts' height
            marker = data.xpos[cart1] + np.array([result.ref[i, 0] - result.x[i, 0], 0.0, MARKER_HALF_HEIGHT_M])
            lines = [
                f"{label}  t = {result.t_s[i]:6.2f} s".strip(),
                f"z1 = y1 - y_d = {error_mm[i]:+8.4f} mm",
                LEGEND,
            ]
            yield renderer.render(data, marker), lines
    finally:
        renderer.close()


def frame_stride(result) -> int:
    """Control periods per video frame (the frames are RATE_HZ apart)."""
    return max(1, round(1.0 / (RATE_HZ * result.control_period_s)))


def frame_count(result) -> int:
    """How many frames the video of `result` has."""
    return -(-result.samples // frame_stride(result))


def write_video(path, scenario, result, *, label: str = "", progress=None) -> object:
    """Render `result` of `scenario` (`frames`) into the MP4 `path` (viz.video); `progress(frames
    so far)` after each frame. Ctrl-C keeps the frames so far (viz.video.write)."""
    from fosc_mj.viz import video

    return video.write(path, frames(scenario, result, label=label), RATE_HZ, progress=progress)
