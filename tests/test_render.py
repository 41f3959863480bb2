"""Tracking videos: off-screen rendering of MuJoCo runs (issue: tracking videos, EGL)."""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wmr import loop
from wmr import render as R
from wmr.errors import BackendError, ConfigError, OutputExistsError
from wmr.scenario import presets

ROOT = Path(__file__).resolve().parents[1]
W, H, FPS = 320, 240, 30  # small frames keep the suite fast; the size logic is the same
CIRCLE = presets.get("paper-circle")


def _backend_works() -> bool:
    try:
        R.check_backend()
        return True
    except BackendError:
        return False


# CI sets WMR_REQUIRE_GL=1 (.ci/run): there a broken EGL fails these tests instead of
# silently skipping them.
needs_gl = pytest.mark.skipif(
    not _backend_works() and not os.environ.get("WMR_REQUIRE_GL"),
    reason="no OpenGL backend here (set WMR_REQUIRE_GL=1 to fail)",
)


@pytest.fixture(scope="module")
def top_run():
    """paper-circle, 2 s, top camera, frames in memory."""
    return R.render_run(
        CIRCLE, width=W, height=H, fps=FPS, camera="top", duration=2.0, progress=False
    )


def _read_back(path: Path):
    import imageio_ffmpeg

    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    return meta, sum(1 for _ in gen)


# --- frame schedule (pure) --------------------------------------------------------------------


def test_frame_schedule_exact_when_control_dt_divides_the_frame_period():
    sc = CIRCLE.with_duration(2.0)  # control_dt = 1 ms
    steps, times, exact = R.frame_schedule(sc, 25)
    assert exact
    assert len(steps) == 50  # T fps frames, at times [0, T)
    np.testing.assert_array_equal(steps, 40 * np.arange(50))
    np.testing.assert_array_equal(times, steps * sc.control_dt)  # the plant's own t = k dt


def test_frame_schedule_first_step_at_or_after_each_frame_time():
    sc = CIRCLE.with_duration(2.0)
    steps, times, exact = R.frame_schedule(sc, 30)
    assert not exact
    assert len(steps) == 60 and steps[0] == 0 and times[0] == 0.0
    i = np.arange(60)
    # integer check of "first step at or after i/fps": k_i dt >= i/fps > (k_i - 1) dt
    assert np.all(steps * 30 >= i * 1000) and np.all((steps - 1) * 30 < i * 1000)
    lag = times - i / 30
    assert np.all(lag > -1e-12) and np.all(lag < sc.control_dt)
    # non-integer T fps: ceil(T fps) frames, all before T
    steps, times, _ = R.frame_schedule(CIRCLE.with_duration(1.01), 30)
    assert len(steps) == 31 and times[-1] < 1.01


# --- pictures ---------------------------------------------------------------------------------


@needs_gl
def test_video_file_has_the_requested_frames_and_size(tmp_path):
    out = tmp_path / "v.mp4"
    trace = R.render_to_file(
        CIRCLE, out, width=W, height=H, fps=FPS, camera="top", duration=2.0, progress=False
    )
    assert out.is_file() and not (tmp_path / "v.part.mp4").exists()
    meta, n = _read_back(out)  # read back from the file, not from memory
    assert tuple(meta["size"]) == (W, H)
    assert meta["fps"] == pytest.approx(FPS)
    assert n == 2 * FPS  # exact: every frame written is read back (no padding, no drop)
    assert trace.meta["render"]["frames"] == 2 * FPS


@needs_gl
def test_frames_are_not_blank_and_the_robot_moves(top_run):
    trace, frames = top_run
    assert frames.shape == (2 * FPS, H, W, 3) and frames.dtype == np.uint8
    assert frames[0].std() > 10 and frames[-1].std() > 10

    def robot_centroid(img):
        # the chassis is blue (rgba 0.25 0.45 0.75); the floor's checker is darker and greyer
        r, g, b = (img[..., c].astype(int) for c in range(3))
        mask = (b > 150) & (b - r > 70) & (g > 80)
        mask[: H // 4] = False  # the HUD's text box
        ys, xs = np.nonzero(mask)
        assert len(xs) > 20, "robot not found"
        return np.array([xs.mean(), ys.mean()])

    moved_px = np.linalg.norm(robot_centroid(frames[-1]) - robot_centroid(frames[0]))
    # the top view spans ~5.6 m over H = 240 px (~43 px/m); the robot drives ~1 m in 2 s.
    # Half the expected pixel displacement: the blob's centroid shifts as the robot turns.
    metres = np.hypot(trace["x"][-1] - trace["x"][0], trace["y"][-1] - trace["y"][0])
    assert metres > 0.5
    assert moved_px > 0.5 * metres * H / 5.6


@needs_gl
def test_reference_path_is_drawn_in_the_top_view(top_run):
    _, frames = top_run
    img = frames[0].astype(int)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    # path markers rgba (0.95, 0.2, 0.2): strongly red pixels; nothing else in the scene is
    red = (r > 170) & (g < 110) & (b < 110)
    red[H // 2 :, W // 2 :] = False  # the HUD's plot panel (its curve is red too)
    # a 4 m diameter circle at ~43 px/m is ~540 px of perimeter, drawn 2 cm (~1 px) wide and
    # partly under the HUD: ask for a third of it, spread over the circle's width (~170 px)
    assert red.sum() > 180
    xs = np.nonzero(red)[1]
    assert xs.max() - xs.min() > 120


@needs_gl
def test_rendering_does_not_change_the_simulation(top_run):
    trace, _ = top_run
    plain = loop.run(CIRCLE.with_duration(2.0), "mujoco", progress=False)
    assert trace.equal(plain)


@needs_gl
def test_pretty_quality_and_track_camera_render():
    trace, frames = R.render_run(
        presets.get("tuned-velocity"),
        width=160,
        height=120,
        fps=10,
        camera="track",
        quality="pretty",
        duration=0.5,
        progress=False,
    )
    assert frames.shape == (5, 120, 160, 3) and frames[-1].std() > 10
    assert trace.meta["render"]["quality"] == "pretty"


# --- errors -----------------------------------------------------------------------------------


def _env(**extra):
    env = dict(os.environ, **extra)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _assert_backend_message(line: str):
    assert "\n" not in line.strip()
    for word in ("egl", "osmesa", "glfw", "libegl1", "libosmesa6", "libglfw3", "MUJOCO_GL"):
        assert word in line


def test_invalid_backend_raises_backend_error_in_one_line():
    code = (
        "import sys\n"
        "from wmr import render\n"
        "from wmr.errors import BackendError\n"
        "try:\n"
        "    render.render_run('paper-circle', duration=0.2, progress=False)\n"
        "except BackendError as e:\n"
        "    print('BackendError:' + str(e)); sys.exit(0)\n"
        "sys.exit(1)\n"
    )
    p = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env=_env(MUJOCO_GL="bogus"),
        cwd=ROOT,
        timeout=120,
    )
    assert p.returncode == 0, p.stderr
    line = p.stdout.strip()
    assert line.startswith("BackendError:")
    _assert_backend_message(line)


def test_module_entry_with_invalid_backend_exits_2_with_one_line(tmp_path):
    out = tmp_path / "X"
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "wmr.render",
            "paper-circle",
            "--duration",
            "0.2",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        env=_env(MUJOCO_GL="bogus"),
        cwd=ROOT,
        timeout=120,
    )
    assert p.returncode == 2
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in p.stderr
    # python -m wmr.render is `wmr render`: the same one-line error
    assert lines[0].startswith("wmr: error: MUJOCO_GL: no usable OpenGL backend")
    _assert_backend_message(lines[0])
    assert not out.exists()


def _args(*argv):
    parser = argparse.ArgumentParser()
    R.add_render_arguments(parser)
    return parser.parse_args(list(argv))


@pytest.mark.parametrize(
    "argv, match",
    [
        (("paper-circle", "--camera", "side"), r"camera: .*'track', 'top'"),
        (("paper-circle", "--quality", "best"), r"quality: .*'fast', 'pretty'"),
        (("paper-circle", "--width", "641"), r"width: must be even"),
        (("paper-circle", "--fps", "thirty"), r"fps: expected an integer"),
        (("paper-circle", "--duration", "-1"), r"duration"),
        (("no-such-preset",), r"unknown preset 'no-such-preset'; presets: paper-velocity"),
    ],
)
def test_cli_rejects_bad_input_before_writing(tmp_path, argv, match):
    out = tmp_path / "o"
    with pytest.raises(ConfigError, match=match):
        R.cli_render(_args(*argv, "--out", str(out)))
    assert not out.exists()


def test_module_entry_is_wmr_render(tmp_path):
    """``python -m wmr.render`` parses like ``wmr render``: a usage error is wmr's one line."""
    p = subprocess.run(
        [sys.executable, "-m", "wmr.render", "paper-circle", "--bogus"],
        capture_output=True,
        text=True,
        env=_env(),
        cwd=tmp_path,
        timeout=120,
    )
    assert p.returncode == 2 and p.stdout == ""
    assert p.stderr.splitlines() == [
        "wmr: error: unrecognized arguments: --bogus (see 'wmr render --help')"
    ]
    assert list(tmp_path.iterdir()) == []


def test_glfw_without_display_is_one_line_without_warnings(tmp_path):
    """MUJOCO_GL=glfw on a machine without a display: GLFW's warnings while the backend is
    probed are silenced; what remains is wmr's one error line (or, with a display, a video)."""
    env = _env(MUJOCO_GL="glfw")
    env.pop("DISPLAY", None)
    env.pop("WAYLAND_DISPLAY", None)
    out = tmp_path / "o"
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "wmr.render",
            "paper-circle",
            "--duration",
            "0.1",
            "--width",
            "64",
            "--height",
            "48",
            "--fps",
            "10",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=120,
    )
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert "Warning" not in p.stderr and "GLFWError" not in p.stderr, p.stderr
    assert p.returncode == 2 and len(lines) == 1 and lines[0].startswith("wmr: error: MUJOCO_GL")
    assert not out.exists()


def test_python_api_takes_study_scenarios_by_name():
    from wmr.outputs.report import resolve_scenario

    assert R._as_scenario("study-incline") is presets.get("study-incline")
    assert resolve_scenario("study-incline") is presets.get("study-incline")
    with pytest.raises(ConfigError, match="study-incline"):  # the list names them
        R._as_scenario("no-such")


@needs_gl
def test_wmr_render_accepts_study_scenarios(tmp_path, capsys):
    """`wmr render` resolves SCENARIO as `wmr run` does: the study scenarios too."""
    from wmr import cli

    out = tmp_path / "inc"
    rc = cli.main(
        [
            "render",
            "study-incline",
            "--duration",
            "0.2",
            "--width",
            "64",
            "--height",
            "48",
            "--fps",
            "10",
            "--out",
            str(out),
        ]
    )
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    from wmr import scenario

    assert scenario.load(out / "scenario.toml") == presets.get("study-incline").with_duration(0.2)
    assert _read_back(out / "video.mp4")[1] == 2  # 0.2 s at 10 fps, exactly


def test_cli_refuses_a_non_empty_out_without_force(tmp_path):
    out = tmp_path / "busy"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    with pytest.raises(OutputExistsError, match="--force"):
        R.cli_render(_args("paper-circle", "--duration", "0.2", "--out", str(out)))
    assert [p.name for p in out.iterdir()] == ["keep.txt"]


@needs_gl
def test_cli_writes_video_trace_and_scenario(tmp_path, capsys):
    out = tmp_path / "run"
    rc = R.cli_render(
        _args(
            "tuned-circle",
            "--duration",
            "0.5",
            "--width",
            "160",
            "--height",
            "120",
            "--fps",
            "10",
            "--camera",
            "top",
            "--out",
            str(out),
        )
    )
    assert rc == 0
    assert sorted(p.name for p in out.iterdir()) == ["scenario.toml", "trace.npz", "video.mp4"]
    meta, n = _read_back(out / "video.mp4")
    assert tuple(meta["size"]) == (160, 120) and n == 5  # 0.5 s at 10 fps, exactly
    from wmr import scenario
    from wmr.trace import Trace

    assert scenario.load(out / "scenario.toml").duration == 0.5
    assert Trace.load(out / "trace.npz")["t"][-1] == pytest.approx(0.5)
    assert "wrote" in capsys.readouterr().out


@needs_gl
def test_wmr_run_video_trace_is_bit_identical_to_the_unfilmed_run(tmp_path, capsys):
    """``wmr run --plant mujoco --video`` films the one simulation it records: the saved trace
    equals that of ``wmr run`` without --video, bit for bit."""
    from wmr import cli
    from wmr.trace import Trace

    common = ["run", "tuned-circle", "--plant", "mujoco", "--duration", "0.5", "--no-figures"]
    assert cli.main(common + ["--out", str(tmp_path / "plain")]) == 0
    assert cli.main(common + ["--video", "--out", str(tmp_path / "filmed")]) == 0
    plain = Trace.load(tmp_path / "plain" / "trace.npz")
    filmed = Trace.load(tmp_path / "filmed" / "trace.npz")
    assert plain.equal(filmed)
    meta, n = _read_back(tmp_path / "filmed" / "video.mp4")
    assert tuple(meta["size"]) == (640, 480) and n == 15  # 0.5 s at 30 fps, exactly
    assert not (tmp_path / "plain" / "video.mp4").exists()


def test_wmr_run_video_needs_the_mujoco_plant(tmp_path, capsys):
    from wmr import cli

    out = tmp_path / "o"
    assert cli.main(["run", "paper-circle", "--video", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "video" in err[0] and "mujoco" in err[0]
    assert not out.exists()


@pytest.mark.slow
@needs_gl
def test_reproduce_lists_the_videos_of_the_filmed_runs(tmp_path, capsys):
    """report.md's run list links video.mp4 for the filmed runs (paper-circle, tuned-circle on
    MuJoCo), and every link of the report exists."""
    import re

    from wmr import cli

    out = tmp_path / "rep"
    assert (
        cli.main(["reproduce", "--plants", "mujoco", "--duration-scale", "0.01", "--out", str(out)])
        == 0
    )
    report = (out / "report.md").read_text()
    runs = {ln.split("**")[1]: ln for ln in report.splitlines() if ln.startswith("- **")}
    for name in cli.REPRODUCE_VIDEOS:
        assert f"[video.mp4]({name}-mujoco/video.mp4)" in runs[f"{name}-mujoco"]
    assert "video.mp4" not in runs["paper-velocity-mujoco"]
    for target in re.findall(r"\]\(([^)]+)\)", report):
        assert (out / target).exists(), target


# --- HUD (pure: Pillow only) ------------------------------------------------------------------

_HUD_VALUES = {
    "t": 12.34,
    "de_v": -1.5095,
    "de_w": -0.6463,
    "d_v": -10.0,
    "d_w": 0.15,
    "v": 0.49,
    "omega": 0.354,
    "pos_err": 4.0106,
    "theta_e": 1.2322,
}
_LEGEND = "scale: arrow 0.4 m = 0.0998 N, arc 270 deg = 0.15 N m"


@pytest.mark.parametrize(
    "size", [(640, 480), (320, 240), (160, 120), (640, 120), (1920, 1080), (16, 16)]
)
@pytest.mark.parametrize("trajectory", [False, True])
def test_hud_text_fits_the_frame_at_every_size(size, trajectory):
    """Every line the HUD draws fits the frame's width (measured with the font it is drawn
    with), the text box covers at most half the frame's height, the plot label fits the
    panel, and nothing outside the box and the panel is touched."""
    from wmr.render.hud import CURVE_COLOURS, Hud

    w, h = size
    hud = Hud(w, h, "paper-velocity  [mujoco, track, fast]", trajectory, 20.0, legend=_LEGEND)
    rows = hud.layout(_HUD_VALUES)
    assert rows, "no text at all"
    for text, font in rows:
        assert font.getlength(text) <= w - 2 * hud.pad, text
    assert 2 * hud.pad + hud.line_h * len(rows) <= max(h // 2, 2 * hud.pad + 2 * hud.line_h)
    names = (("|pos err|", "m"),) if trajectory else (("e'_v", "m/s"), ("e'_w", "rad/s"))
    x0, y0, x1, y1 = hud.panel
    label = hud.plot_label(names, 1.234, x1 - x0 - 6)
    assert sum(hud.small.getlength(t) for t, _ in label) <= x1 - x0 - 6
    frame = np.zeros((h, w, 3), np.uint8) + 200
    t = np.linspace(0.0, 10.0, 50)
    curves = tuple(np.sin(t + k) for k in range(len(names)))
    hud.draw(frame, _HUD_VALUES, t, curves, names)
    touched = np.any(frame != 200, axis=2)
    # the text box of a first frame: the widest row's measured length plus the padding, one
    # line per row (drawn in whole pixels, so the measured length is rounded up)
    box_w = min(w, math.ceil(max(font.getlength(text) for text, font in rows)) + 2 * hud.pad)
    box_h = min(h, 2 * hud.pad + hud.line_h * len(rows))
    # its far corner lies in the padding, darkened from 200 to 75 (>> 1, then less its quarter)
    assert (frame[box_h - 1, box_w - 1] == 75).all() and (frame[0, 0] == 75).all()
    touched[:box_h, :box_w] = False
    touched[y0:y1, x0:x1] = False
    assert not touched.any()
    if size == (640, 480):  # full label, each curve named in its colour
        assert [t for t, _ in label[: len(names)]] == [
            f"{n} [{u}]" if i == 0 else f" {n} [{u}]" for i, (n, u) in enumerate(names)
        ]
        assert [c for _, c in label][: len(names)] == list(CURVE_COLOURS[: len(names)])
        assert "max 1.23" in label[-1][0]
        assert len(rows) == 6  # nothing wrapped or dropped at the default size


def test_hud_wraps_between_quantities_not_inside_them():
    from wmr.render.hud import _font, _wrap

    font = _font(13)
    text = "e'_v =  -1.5095 m/s   e'_w =  -0.6463 rad/s"
    room = font.getlength("  e'_w =  -0.6463 rad/s")  # the longer piece fits, both do not
    lines = _wrap(text, font, room)
    assert lines == ["e'_v =  -1.5095 m/s", "  e'_w =  -0.6463 rad/s"]
    assert _wrap(text, font, 10_000) == [text]
    cut = _wrap("abcdefghijklmnop", font, font.getlength("abcdef~"))
    assert cut == ["abcdef~"]
