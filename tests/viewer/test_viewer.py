"""The meshcat viewer: kinematics of what it draws, timing of the playback, its server's
hygiene (loopback only, stopped after use), and the exported page in headless Chromium."""

from __future__ import annotations

import contextlib
import fcntl
import io
import os
import re
import signal
import socket
import struct
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

import pd_ilc
from pd_ilc.cli.main import main
from pd_ilc.spec.paper import paper_case
from pd_ilc.viewer import scene as viewer

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


# -- fixtures ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def paper_history() -> pd_ilc.History:
    """Three trials of 1.5 s of the paper's case (switched gains)."""
    case = paper_case(n_trials=3)
    return pd_ilc.run_ilc(
        case.robot,
        case.trajectory,
        case.switched_law(),
        n_trials=3,
        duration=1.5,
        disturbance=case.disturbance,
        name="switched",
    )


@pytest.fixture(scope="module")
def results_dir(tmp_path_factory, paper_history) -> Path:
    """A folder laid out like ``pd-ilc paper --out DIR`` (only the switched history)."""
    out = tmp_path_factory.mktemp("paper")
    paper_history.save(out / "switched")
    return out


@pytest.fixture(scope="module")
def ur5_history() -> pd_ilc.History:
    """One short UR5 trial (the arm must only move a little for the mesh check)."""
    robot = pd_ilc.load_robot("ur5")
    offsets = np.array([0.0, -1.3, 1.6, -1.8, -1.6, 0.0])
    traj = pd_ilc.SumOfSines(
        amplitudes=np.full(6, 0.2), frequencies=np.full(6, 2.0), offsets=offsets
    )
    law = pd_ilc.SwitchedPDLaw(
        kp0=np.array([300, 300, 150, 30, 30, 10.0]), kd0=np.array([30, 30, 15, 3, 3, 1.0])
    )
    return pd_ilc.run_ilc(robot, traj, law, n_trials=1, duration=0.5, dt=2e-3)


@pytest.fixture(scope="module")
def browser():
    if not CHROMIUM.exists():
        pytest.fail(
            "Debian chromium is missing at /usr/bin/chromium: apt-get install chromium "
            "(.ci/run does it)"
        )
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()


def render(browser, page_path: Path, waits_ms, size=(640, 480)):
    """Screenshots of a file:// page after each wait, and what the page logged.

    Every request that is not for the file itself is recorded and aborted (no network).
    """
    from PIL import Image

    context = browser.new_context(viewport={"width": size[0], "height": size[1]})
    page = context.new_page()
    errors: list[str] = []
    foreign: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(f"pageerror: {e}"))
    url = page_path.resolve().as_uri()

    def route(r):
        if r.request.url == url or r.request.url.startswith("data:"):
            r.continue_()
        else:
            foreign.append(r.request.url)
            r.abort()

    page.route("**/*", route)
    page.goto(url, wait_until="load")
    shots = []
    for wait in waits_ms:
        page.wait_for_timeout(wait)
        png = page.screenshot()
        shots.append(np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16))
    context.close()
    return shots, errors, foreign


def _save(image: np.ndarray, path: Path) -> None:
    """Keep a screenshot beside the test's files (for looking at a failure)."""
    from PIL import Image

    Image.fromarray(image.astype(np.uint8)).save(path)


def changed_fraction(a: np.ndarray, b: np.ndarray, threshold: int = 40) -> float:
    """Fraction of pixels whose summed |RGB difference| exceeds ``threshold``."""
    return float((np.abs(a - b).sum(axis=2) > threshold).mean())


def empty_page(camera_position: np.ndarray, out: Path) -> Path:
    """The same meshcat page and camera with nothing in the scene."""
    with viewer.MeshcatServer() as server:
        vis = server.visualizer()
        x, y, z = (float(c) for c in camera_position)
        vis["/Cameras/default/rotated/<object>"].set_property("position", [x, z, -y])
        out.write_text(vis.static_html(), encoding="utf-8")
    return out


# -- kinematics and timing --------------------------------------------------------------
def test_end_effector_path_is_the_paper_arms_forward_kinematics():
    robot = viewer.load_visual_robot("paper")
    assert robot.ee_frame == "tool"
    rng = np.random.default_rng(7)
    theta = rng.uniform(-np.pi, np.pi, size=(50, 2))
    path = robot.end_effector_path(theta)
    l1, l2 = 1.0, 0.5  # link lengths of urdf/paper_two_link.urdf [m]
    q1, q12 = theta[:, 0], theta[:, 0] + theta[:, 1]
    # joints turn about -y: positive angles lift the arm from +x towards +z
    expected = np.stack(
        [l1 * np.cos(q1) + l2 * np.cos(q12), np.zeros(50), l1 * np.sin(q1) + l2 * np.sin(q12)],
        axis=1,
    )
    np.testing.assert_allclose(path, expected, atol=1e-12)
    poses, ee = robot.placements(theta[3])
    np.testing.assert_allclose(ee, expected[3], atol=1e-12)
    assert len(poses) == robot.visual_model.ngeoms


def test_playback_is_real_time_by_default_and_speed_scales_it(paper_history):
    h = paper_history
    duration = float(h.t[-1] - h.t[0])
    real = viewer.sample_playback(h, viewer.PlaybackOptions(fps=30.0))
    per_trial = round(duration * 30) + 1
    assert real.n_frames == h.n_trials * per_trial
    np.testing.assert_array_equal(real.trial, np.repeat(np.arange(h.n_trials), per_trial))
    # frame k of a trial shows history time k / fps: one second of history per second
    np.testing.assert_allclose(real.history_time[:per_trial], np.arange(per_trial) / 30.0)
    np.testing.assert_allclose(np.diff(real.frame_time), 1 / 30.0)
    assert real.duration == pytest.approx(h.n_trials * per_trial / 30.0 - 1 / 30.0)
    # the frames hold the recorded motion of that trial, and the desired motion
    k = per_trial + 15  # trial 1, history time 0.5 s: on the 1 ms grid
    i = round(float(real.history_time[k]) / float(h.t[1] - h.t[0]))
    np.testing.assert_allclose(real.theta[k], h.trials[1].result.q[i], atol=1e-12)
    np.testing.assert_allclose(real.theta_desired[k], h.qd[i], atol=1e-12)

    fast = viewer.sample_playback(h, viewer.PlaybackOptions(trial=2, speed=2.0, fps=30.0))
    # 22.5 frame intervals: 23 intervals, the last one clamped to the final sample
    assert fast.n_frames == int(np.ceil(duration * 30 / 2)) + 1
    assert set(fast.trial) == {2}
    np.testing.assert_allclose(np.diff(fast.history_time)[:-1], 2.0 / 30.0)
    assert fast.history_time[-1] == pytest.approx(duration)
    np.testing.assert_allclose(fast.theta[-1], h.trials[2].result.q[-1], atol=1e-12)


def test_trial_colours_follow_the_plots_viridis_scale():
    import matplotlib.pyplot as plt

    cmap = plt.get_cmap("viridis")
    for j, x in ((0, 0.0), (2, 0.45), (4, 0.9)):
        np.testing.assert_allclose(viewer.trial_colour(j, 5), cmap(x)[:3], atol=0.02)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"speed": 0.0}, "speed must be a finite positive number"),
        ({"fps": -1.0}, "fps must be a finite positive number"),
        ({"trial": -1}, "trial must be a trial index >= 0"),
        ({"ghost_opacity": 1.5}, r"ghost_opacity must be in \[0, 1\]"),
        ({"path_points": 1}, "path_points must be at least 2"),
    ],
)
def test_playback_options_reject_bad_values(kwargs, match):
    with pytest.raises(pd_ilc.ConfigError, match=match):
        viewer.PlaybackOptions(**kwargs)


def test_a_missing_trial_and_a_wrong_robot_are_refused(paper_history):
    with pytest.raises(pd_ilc.ConfigError, match=r"trial 7 does not exist; .* trials 0\.\.2"):
        viewer.sample_playback(paper_history, viewer.PlaybackOptions(trial=7))
    ur5 = viewer.load_visual_robot("ur5")
    with pytest.raises(pd_ilc.ConfigError, match="recorded with \\['joint1', 'joint2'\\]"):
        viewer.show_history(None, paper_history, ur5)
    with pytest.raises(pd_ilc.ConfigError, match=r"must be written to a \.html file"):
        viewer.export_html(paper_history, "out.txt")


# -- the server -------------------------------------------------------------------------
def _ipv4_addresses() -> list[str]:
    """IPv4 addresses of this machine's interfaces other than loopback (SIOCGIFADDR)."""
    found = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for _, name in socket.if_nameindex():
            try:
                packed = fcntl.ioctl(s.fileno(), 0x8915, struct.pack("256s", name[:15].encode()))
            except OSError:  # no IPv4 address on this interface
                continue
            addr = socket.inet_ntoa(packed[20:24])
            if not addr.startswith("127."):
                found.append(addr)
    return found


def _listening_addresses(port: int) -> set[str]:
    """Local IPv4 addresses with a listening TCP socket on ``port`` (from /proc/net/tcp)."""
    out = set()
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        local, state = line.split()[1], line.split()[3]
        host, hexport = local.split(":")
        if state == "0A" and int(hexport, 16) == port:
            out.add(socket.inet_ntoa(struct.pack("<I", int(host, 16))))
    return out


def _refused(host: str, port: int) -> bool:
    try:
        with socket.create_connection((host, port), timeout=2.0):
            return False
    except ConnectionRefusedError:
        return True


def _ports(server: viewer.MeshcatServer) -> tuple[int, int]:
    web = int(re.search(r":(\d+)/", server.web_url).group(1))
    zmq = int(server.zmq_url.rsplit(":", 1)[1])
    return web, zmq


def test_server_answers_on_loopback_only_and_is_gone_after_stop(tmp_path):
    log = tmp_path / "meshcat.log"
    with viewer.MeshcatServer(log) as server:
        pid = server.pid
        web, zmq = _ports(server)
        assert server.web_url == f"http://127.0.0.1:{web}/static/"
        page = urllib.request.urlopen(server.web_url, timeout=5).read().decode()
        assert "meshcat" in page.lower()
        # both ports are bound to 127.0.0.1 and nothing else (meshcat alone binds 0.0.0.0)
        assert _listening_addresses(web) == {"127.0.0.1"}
        assert _listening_addresses(zmq) == {"127.0.0.1"}
        others = _ipv4_addresses()
        for addr in others:  # and another interface of this machine refuses them
            assert _refused(addr, web), f"web port {web} answers on {addr}"
            assert _refused(addr, zmq), f"ZeroMQ port {zmq} answers on {addr}"
        vis = server.visualizer()
        vis["probe"].set_transform(np.eye(4))  # the ZeroMQ side answers too
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    assert _refused("127.0.0.1", web)
    assert _listening_addresses(web) == set()
    assert "web_url=" in log.read_text()
    with pytest.raises(viewer.ViewerError, match="not running; start it first"):
        server.visualizer()


def test_server_stops_by_itself_when_its_parent_dies(tmp_path):
    script = (
        "import os, sys\n"
        "from pd_ilc.viewer.scene import MeshcatServer\n"
        "s = MeshcatServer().start()\n"
        "print(s.web_url, flush=True)\n"
        "os._exit(0)\n"  # no clean-up at all: the parent just vanishes
    )
    out = subprocess.run(
        [sys.executable, "-W", "ignore", "-c", script],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    port = int(re.search(r":(\d+)/static", out.stdout).group(1))
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and not _refused("127.0.0.1", port):
        time.sleep(0.1)
    assert _refused("127.0.0.1", port)


def test_cli_play_serves_the_history_and_ctrl_c_stops_it(results_dir):
    proc = subprocess.Popen(
        [sys.executable, "-W", "ignore", "-m", "pd_ilc.cli", "play", str(results_dir)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        lines = []
        url = None
        deadline = time.monotonic() + 60
        while url is None and time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line)
            if line.startswith("http://"):
                url = line.strip()
        assert url is not None, "".join(lines)
        assert url.startswith("http://127.0.0.1:")
        assert urllib.request.urlopen(url, timeout=5).status == 200
        pid_line = proc.stdout.readline()
        server_pid = int(re.search(r"server pid (\d+)", pid_line).group(1))
        proc.send_signal(signal.SIGINT)
        rest, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, rest
    assert "stopping the meshcat server" in rest
    assert _refused("127.0.0.1", int(re.search(r":(\d+)/", url).group(1)))
    status = Path(f"/proc/{server_pid}/status")
    assert not status.exists() or "State:\tZ" in status.read_text()


# -- the exported page in Chromium ------------------------------------------------------
def test_exported_html_shows_the_arm_learning_in_chromium(results_dir, tmp_path, browser):
    out = tmp_path / "switched.html"
    with contextlib.redirect_stdout(io.StringIO()) as printed:
        assert main(["export-html", str(results_dir), str(out)]) == 0
    assert f"wrote {out}" in printed.getvalue()
    html = out.read_text(encoding="utf-8")
    assert "<script src=" not in html and "http://" not in html.split("<script>")[0]
    history = pd_ilc.History.load(results_dir / "switched")
    info_camera = viewer._camera_position(
        viewer.robot_for_history(history).end_effector_path(history.qd)
    )
    (shot_a, shot_b), errors, foreign = render(browser, out, [1000, 1500])
    blank = empty_page(info_camera, tmp_path / "empty.html")
    (empty,), empty_errors, _ = render(browser, blank, [800])
    for name, image in (("a", shot_a), ("b", shot_b), ("empty", empty)):
        _save(image, tmp_path / f"paper_{name}.png")
    assert errors == [] and empty_errors == []
    assert foreign == []  # it plays from file:// with no network
    # the arm, its ghost and the paths are drawn: the page differs from the empty scene
    # (they cover 0.9-1.0 % of the 640 x 480 shot, by frame; an empty scene differs by 0)
    assert changed_fraction(shot_a, empty) > 0.005
    # and the animation plays: two moments differ
    assert changed_fraction(shot_a, shot_b) > 0.002


def _silhouette_share(shot: np.ndarray, blank: np.ndarray) -> tuple[float, float]:
    """Share of the drawn pixels in the largest connected blob, and the drawn fraction."""
    from scipy import ndimage

    mask = np.abs(shot - blank).sum(axis=2) > 40
    labels, _ = ndimage.label(mask, structure=np.ones((3, 3)))
    sizes = np.bincount(labels.ravel())[1:]
    return float(sizes.max() / sizes.sum()), float(mask.mean())


def test_ur5_collada_meshes_render_as_one_connected_arm(ur5_history, tmp_path, browser):
    robot = viewer.robot_for_history(ur5_history)
    options = viewer.PlaybackOptions(ghost_opacity=0.0, paths=False, loop=False)
    with viewer.MeshcatServer() as server:
        vis = server.visualizer()
        info = viewer.show_history(vis, ur5_history, robot, options)
        ours = tmp_path / "ur5.html"
        ours.write_text(vis.static_html(), encoding="utf-8")
    assert info.skipped == ()
    empty = empty_page(info.camera_position, tmp_path / "empty.html")
    size = (480, 360)
    (blank,), _, _ = render(browser, empty, [300], size)
    (shot,), errors, _ = render(browser, ours, [800], size)
    assert errors == []
    share, drawn = _silhouette_share(shot, blank)
    _save(shot, tmp_path / "ur5.png")
    print(f"UR5 drawn with DaeMeshGeometry: {drawn:.2%} of the view, largest blob {share:.1%}")
    assert drawn > 0.02  # the arm is in view
    assert share > 0.98, f"the UR5 falls apart: largest blob holds {share:.1%} of it"

    # The check can fail: Pinocchio's own Collada loading draws the links apart.
    from pinocchio.visualize import MeshcatVisualizer

    final = ur5_history.trials[0].result.q[-1]
    with viewer.MeshcatServer() as server:
        vis = server.visualizer()
        pin_vis = MeshcatVisualizer(robot.model, robot.visual_model, robot.visual_model)
        with contextlib.redirect_stdout(io.StringIO()):
            pin_vis.initViewer(viewer=vis)
            pin_vis.loadViewerModel()
        pin_vis.display(robot.configuration(final))
        x, y, z = (float(c) for c in info.camera_position)
        vis["/Cameras/default/rotated/<object>"].set_property("position", [x, z, -y])
        theirs = tmp_path / "pinocchio_default.html"
        theirs.write_text(vis.static_html(), encoding="utf-8")
    (shot,), _, _ = render(browser, theirs, [800], size)
    share_default, drawn = _silhouette_share(shot, blank)
    _save(shot, tmp_path / "pinocchio_default.png")
    print(f"UR5 drawn by Pinocchio: {drawn:.2%} of the view, largest blob {share_default:.1%}")
    assert share_default < 0.95
