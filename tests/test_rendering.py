"""Rendering without and with a display: the automatic MUJOCO_GL, the human viewer under Xvfb, and the clean
error where no window can be opened. Each case runs in a fresh Python, since mujoco reads MUJOCO_GL once."""

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
DISPLAY_VARIABLES = ("DISPLAY", "WAYLAND_DISPLAY", "MUJOCO_GL")

OPEN_VIEWER = """
import sys
from magbot_rl.rendering import DisplayUnavailableError, HumanViewer
from magbot_rl.sim.simulation import Simulation

sim = Simulation()
try:
    viewer = HumanViewer(sim.model, sim.data)
except DisplayUnavailableError as error:
    print("refused:", error)
    sys.exit(0)
for _ in range(5):
    sim.step()
    viewer.sync()
print("synced, running:", viewer.is_running, flush=True)
sys.stdin.readline()  # the test takes its screenshot now
viewer.close()
print("closed")
"""

# The env renders itself in reset and step (Gymnasium's convention for render_mode="human").
OPEN_ENV = """
import sys
import gymnasium
from magbot_rl.rendering import DisplayUnavailableError

env = gymnasium.make("envs:MagBot/Reach-v0", render_mode="human")
try:
    env.reset(seed=0)
except DisplayUnavailableError as error:
    print("refused:", error)
    sys.exit(0)
for _ in range(5):
    env.step(env.action_space.sample())
viewer = env.unwrapped._view.viewer
print("synced, running:", viewer is not None and viewer.is_running, flush=True)
sys.stdin.readline()  # the test takes its screenshot now
env.close()
print("closed")
"""


def _environment(**variables: str) -> dict[str, str]:
    """This process's environment without display or backend settings, plus ``variables``."""
    environment = {k: v for k, v in os.environ.items() if k not in DISPLAY_VARIABLES}
    environment["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")]))
    return {**environment, **variables}


def _python(code: str, environment: dict[str, str], **kwargs) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-c", code], cwd=REPO, env=environment, text=True, stdout=subprocess.PIPE, **kwargs
    )


def _colours_on_screen(path: Path) -> int:
    """How many colours the screen in the XWD file that ``Xvfb -fbdir`` keeps up to date shows (32-bit pixels)."""
    raw = np.fromfile(path, dtype=np.uint8)
    header = raw[:100].view(">u4")
    header_size, width, height, bytes_per_line, n_colours = header[0], header[4], header[5], header[12], header[19]
    start = header_size + 12 * n_colours
    pixels = raw[start : start + height * bytes_per_line].reshape(height, bytes_per_line)[:, : 4 * width]
    return len(np.unique(pixels.view("<u4") & 0xFFFFFF))  # B, G, R, pad: the pad byte is not a colour


@pytest.fixture
def xvfb(tmp_path):
    """A virtual X display on a free number; yields (DISPLAY, path of its screen as an XWD file)."""
    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (apt-get install xvfb)")
    read_end, write_end = os.pipe()
    server = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write_end), "-screen", "0", "1024x768x24", "-fbdir", str(tmp_path), "-nolisten",
         "tcp"],
        pass_fds=[write_end], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    os.close(write_end)
    with os.fdopen(read_end) as display_number:  # Xvfb writes the number it chose once it accepts clients
        number = display_number.readline().strip()
    try:
        assert number, f"Xvfb did not start (exit code {server.poll()})"
        yield f":{number}", tmp_path / "Xvfb_screen0"
    finally:
        server.terminate()
        server.wait(timeout=10)


@pytest.mark.parametrize("code", [OPEN_VIEWER, OPEN_ENV], ids=["viewer", "env"])
@pytest.mark.parametrize("mujoco_gl", [None, "egl"], ids=["unset", "egl"])  # the viewer draws through GLFW anyway
def test_human_viewer_draws_under_xvfb(xvfb, mujoco_gl, code):
    display, screen_file = xvfb
    assert _colours_on_screen(screen_file) == 1
    environment = _environment(DISPLAY=display, **({"MUJOCO_GL": mujoco_gl} if mujoco_gl else {}))
    viewer = _python(code, environment, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        said = viewer.stdout.readline()
        assert said == "synced, running: True\n", said + viewer.stderr.read()
        colours = 1
        for _ in range(100):  # the viewer's own thread draws; give it up to 10 s
            colours = _colours_on_screen(screen_file)
            if colours > 50:
                break
            time.sleep(0.1)
        assert colours > 50, f"the screen has {colours} colours: nothing was drawn"
        out, err = viewer.communicate("\n", timeout=30)
    finally:
        viewer.kill()
    assert viewer.returncode == 0 and out == "closed\n", out + err


@pytest.mark.parametrize("code", [OPEN_VIEWER, OPEN_ENV], ids=["viewer", "env"])
@pytest.mark.parametrize("display", [None, ":99999"])  # no display at all; one that nothing serves
def test_human_viewer_without_a_display_raises(display, code):
    environment = _environment(**({"DISPLAY": display} if display else {}))
    viewer = _python(code, environment, stderr=subprocess.STDOUT)
    out, _ = viewer.communicate(timeout=120)
    assert viewer.returncode == 0, out  # GLFW's failure inside launch_passive would have exited with 1
    assert out.startswith("refused: render_mode='human' needs a display: GLFW could not be initialised"), out
    assert "rgb_array" in out and "could not initialize GLFW" not in out


@pytest.mark.parametrize(
    ("variables", "expected"),
    [({}, ("egl", "osmesa")), ({"MUJOCO_GL": "glfw"}, ("glfw",)), ({"DISPLAY": ":0"}, ("unset",)),
     ({"WAYLAND_DISPLAY": "wayland-0"}, ("unset",))],
)  # fmt: skip
def test_import_chooses_mujoco_gl_only_without_a_display_or_a_choice(variables, expected):
    code = "import os, magbot_rl; print(os.environ.get('MUJOCO_GL', 'unset'))"
    out, _ = _python(code, _environment(**variables), stderr=subprocess.STDOUT).communicate(timeout=120)
    assert out.strip() in expected, out


def test_rgb_array_without_a_display_or_mujoco_gl():
    code = """
import gymnasium

env = gymnasium.make("envs:MagBot/Reach-v0", render_mode="rgb_array")
env.reset(seed=0)
frame = env.render()
env.close()
print(frame.shape, frame.reshape(-1, 3).std(axis=0).min() > 1.0)
"""
    out, _ = _python(code, _environment(), stderr=subprocess.STDOUT).communicate(timeout=300)
    assert out == "(360, 480, 3) True\n", out
