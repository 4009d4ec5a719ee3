"""Rendering set-up: the OpenGL backend for offscreen frames without a display, and the human viewer.

This module must not import mujoco at import time: :func:`choose_gl_backend` runs from ``magbot_rl/__init__.py``
before mujoco is first imported, because mujoco reads ``MUJOCO_GL`` once, when it is imported
(``mujoco/rendering/classic/gl_context.py``).
"""

from __future__ import annotations

import atexit
import ctypes
import os
import subprocess
import sys
import threading
import time

# Offscreen backends in order of preference, each with the library names PyOpenGL loads for it.
_OFFSCREEN_LIBRARIES = (
    ("egl", ("libEGL.so.1", "libEGL.so")),
    ("osmesa", ("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so")),
)

# Run in a child process: GLFW state (an init, a terminate) must not leak into a process that may already hold a
# viewer, and a broken GL driver then fails the probe instead of the caller. Prints nothing when a window can be
# made, else the reason.
_WINDOW_PROBE = """
import sys
try:
    import glfw
except ImportError as error:
    sys.exit(f"the glfw package could not be imported ({error})")
if not glfw._glfw:  # the same check mujoco.viewer makes on import
    sys.exit("the GLFW library could not be loaded")
reasons = []
glfw.set_error_callback(lambda code, description: reasons.append(description.decode(errors="replace")))
problem = None
if not glfw.init():
    problem = "GLFW could not be initialised"
else:
    glfw.window_hint(glfw.VISIBLE, glfw.FALSE)
    window = glfw.create_window(64, 64, "probe", None, None)
    if window:
        glfw.destroy_window(window)
    else:
        problem = "GLFW could not open an OpenGL window"
glfw.terminate()
if problem is not None:
    print(f"{problem} ({'; '.join(dict.fromkeys(reasons))})" if reasons else problem, end="")
"""
PROBE_TIMEOUT_S = 30.0  # a window that cannot be probed in this time is reported as unavailable
CLOSE_TIMEOUT_S = 10.0  # how long close() waits for the viewer's threads to end


class DisplayUnavailableError(RuntimeError):
    """``render_mode="human"`` was asked for where no window can be opened."""


def choose_gl_backend() -> str | None:
    """Set ``MUJOCO_GL`` to an offscreen backend when the user has set none and there is no display.

    "egl" where libEGL loads, else "osmesa" where libOSMesa loads; nothing on other systems than Linux, with a
    display (``DISPLAY`` or ``WAYLAND_DISPLAY``), when ``MUJOCO_GL`` is already set, or when mujoco is already
    imported (it has read ``MUJOCO_GL`` then). An unusable backend is never set: mujoco fails to import with
    ``MUJOCO_GL=osmesa`` and no libOSMesa. Returns the backend set, or None when it left the environment alone.
    """
    if os.environ.get("MUJOCO_GL") or os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return None
    if not sys.platform.startswith("linux") or "mujoco" in sys.modules:
        return None
    for backend, library_names in _OFFSCREEN_LIBRARIES:
        if any(_loads(name) for name in library_names):
            os.environ["MUJOCO_GL"] = backend
            return backend
    return None


def _loads(library_name: str) -> bool:
    try:
        ctypes.CDLL(library_name)
    except OSError:
        return False
    return True


def window_problem() -> str | None:
    """Why no OpenGL window can be opened here (as GLFW, which the MuJoCo viewer uses, says), or None if one can."""
    try:
        probe = subprocess.run(
            [sys.executable, "-c", _WINDOW_PROBE], capture_output=True, text=True, timeout=PROBE_TIMEOUT_S
        )
    except subprocess.TimeoutExpired:
        return f"opening a test window took longer than {PROBE_TIMEOUT_S:.0f} s"
    if probe.returncode == 0 and not probe.stdout:
        return None
    said = probe.stdout.strip() or probe.stderr.strip()  # a reason, else the last line of a traceback
    return said.splitlines()[-1] if said else f"the window probe exited with code {probe.returncode}"


class HumanViewer:
    """MuJoCo's passive viewer on ``(model, data)``, for ``render_mode="human"``.

    It opens only after :func:`window_problem` found that a window can be made, so that a missing display raises
    :class:`DisplayUnavailableError` instead of ending the process (``launch_passive`` calls ``mju_error``, which
    exits). ``MUJOCO_GL`` does not matter here: the viewer always draws through GLFW, and works with a display
    whether ``MUJOCO_GL`` is "egl", "osmesa" or unset.
    """

    def __init__(self, model, data, *, fps: float | None = None) -> None:
        """``fps``: at most this many :meth:`sync` calls a second (they sleep for the rest), None for no limit."""
        problem = window_problem()
        if problem is not None:
            raise DisplayUnavailableError(
                f"render_mode='human' needs a display: {problem}. Use render_mode='rgb_array' for frames without a "
                "display, or start one (for example `xvfb-run -a python ...`)."
            )
        from mujoco import viewer  # only now: importing it needs the GLFW library

        before = set(threading.enumerate())
        self._handle = viewer.launch_passive(model, data)
        # The viewer draws in threads of its own; a process that exits while they still tear the window down
        # crashes (SIGSEGV in about half the runs here), so close() waits for them, also at exit.
        self._threads = [thread for thread in threading.enumerate() if thread not in before]
        atexit.register(self.close)
        self._period_s = 0.0 if fps is None else 1.0 / fps
        self._last_sync_s = -float("inf")

    @property
    def is_running(self) -> bool:
        """Whether the window is open (the user may have closed it)."""
        return self._handle is not None and self._handle.is_running()

    def sync(self) -> None:
        """Show the current state of ``data``; does nothing once the window is closed."""
        if self._handle is None:
            return
        wait_s = self._last_sync_s + self._period_s - time.perf_counter()
        if wait_s > 0:
            time.sleep(wait_s)
        self._handle.sync()
        self._last_sync_s = time.perf_counter()

    def close(self) -> None:
        """Close the window and wait until the viewer's threads have ended."""
        if self._handle is None:
            return
        self._handle.close()
        self._handle = None
        for thread in self._threads:
            thread.join(CLOSE_TIMEOUT_S)
        atexit.unregister(self.close)


class SceneView:
    """What an env renders with: offscreen frames from the "overview" camera (``"rgb_array"``) or the human viewer
    in real time (``"human"``), opened on first use; one for the Gymnasium and the PettingZoo envs."""

    def __init__(self, render_mode: str | None, width_px: int, height_px: int, fps: float) -> None:
        self.render_mode, self._size, self._fps = render_mode, (height_px, width_px), fps
        self._renderer = None
        self._viewer: HumanViewer | None = None

    @property
    def viewer(self) -> HumanViewer | None:
        """The human viewer, once ``"human"`` rendering has opened it."""
        return self._viewer

    def __getstate__(self) -> dict:
        """A copy has no renderer or window yet: it opens its own on its first render."""
        return {**self.__dict__, "_renderer": None, "_viewer": None}

    def render(self, model, data):
        """An ``(height, width, 3)`` uint8 frame (``"rgb_array"``), else None after showing the state (``"human"``:
        DisplayUnavailableError without a display)."""
        if self.render_mode == "rgb_array":
            if self._renderer is None:
                import mujoco

                self._renderer = mujoco.Renderer(model, *self._size)
            self._renderer.update_scene(data, camera="overview")
            return self._renderer.render()
        if self.render_mode == "human":
            if self._viewer is None:
                self._viewer = HumanViewer(model, data, fps=self._fps)
            self._viewer.sync()
        return None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
