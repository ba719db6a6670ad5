"""The exported page in headless Chromium: the arm learning, played from file://."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import numpy as np
import pytest
from _browser import file_page, screenshot

import pd_ilc
from pd_ilc.cli.main import main
from pd_ilc.viewer.playback import PlaybackOptions
from pd_ilc.viewer.robot import robot_for_history
from pd_ilc.viewer.scene import _camera_position, show_history
from pd_ilc.viewer.server import MeshcatServer

pytestmark = pytest.mark.slow  # each test renders pages in headless Chromium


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


def render(browser, page_path: Path, waits_ms, size=(640, 480)):
    """Screenshots of a file:// page after each wait, and what the page logged.

    Every request that is not for the file itself is recorded and aborted (no network).
    """
    viewport = {"width": size[0], "height": size[1]}
    with file_page(browser, page_path, viewport) as (page, errors, foreign):
        shots = []
        for wait in waits_ms:
            page.wait_for_timeout(wait)
            shots.append(screenshot(page))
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
    with MeshcatServer() as server:
        vis = server.visualizer()
        x, y, z = (float(c) for c in camera_position)
        vis["/Cameras/default/rotated/<object>"].set_property("position", [x, z, -y])
        out.write_text(vis.static_html(), encoding="utf-8")
    return out


def test_exported_html_shows_the_arm_learning_in_chromium(results_dir, tmp_path, browser):
    out = tmp_path / "switched.html"
    with contextlib.redirect_stdout(io.StringIO()) as printed:
        assert main(["export-html", str(results_dir), str(out)]) == 0
    assert f"wrote {out}" in printed.getvalue()
    html = out.read_text(encoding="utf-8")
    assert "<script src=" not in html and "http://" not in html.split("<script>")[0]
    history = pd_ilc.History.load(results_dir / "switched")
    info_camera = _camera_position(robot_for_history(history).end_effector_path(history.qd))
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


#: The UR5 page is polled every this many ms [ms] until two shots in a row are the same
#: (its Collada meshes are parsed in the page, and its one-pass playback has ended) ...
SETTLE_POLL_MS = 1000
#: ... for at most this many polls.
SETTLE_POLLS = 20


def settled_shot(browser, page_path: Path, size):
    """A screenshot of a file:// page once it has stopped changing, and what it logged."""
    viewport = {"width": size[0], "height": size[1]}
    with file_page(browser, page_path, viewport) as (page, errors, _):
        previous = None
        for _ in range(SETTLE_POLLS):
            page.wait_for_timeout(SETTLE_POLL_MS)
            shot = screenshot(page)
            if previous is not None and np.array_equal(shot, previous):
                break
            previous = shot
        else:
            pytest.fail(f"the page still changed after {SETTLE_POLLS * SETTLE_POLL_MS} ms")
    return shot, errors


def test_ur5_collada_meshes_render_as_one_connected_arm(ur5_history, tmp_path, browser):
    robot = robot_for_history(ur5_history)
    options = PlaybackOptions(ghost_opacity=0.0, paths=False, loop=False)
    with MeshcatServer() as server:
        vis = server.visualizer()
        info = show_history(vis, ur5_history, robot, options)
        ours = tmp_path / "ur5.html"
        ours.write_text(vis.static_html(), encoding="utf-8")
    assert info.skipped == ()
    empty = empty_page(info.camera_position, tmp_path / "empty.html")
    size = (480, 360)
    (blank,), _, _ = render(browser, empty, [300], size)
    # The page parses its Collada meshes asynchronously: under load, 0.8 s and even 3 s
    # after loading a link could still be missing (the arm "fell apart" because wrist 1 was
    # not drawn yet). Judge the page once it has settled.
    shot, errors = settled_shot(browser, ours, size)
    assert errors == []
    share, drawn = _silhouette_share(shot, blank)
    _save(shot, tmp_path / "ur5.png")
    print(f"UR5 drawn with DaeMeshGeometry: {drawn:.2%} of the view, largest blob {share:.1%}")
    assert drawn > 0.02  # the arm is in view
    assert share > 0.98, f"the UR5 falls apart: largest blob holds {share:.1%} of it"

    # The check can fail: Pinocchio's own Collada loading draws the links apart.
    from pinocchio.visualize import MeshcatVisualizer

    final = ur5_history.trials[0].result.q[-1]
    with MeshcatServer() as server:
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
    shot, _ = settled_shot(browser, theirs, size)
    share_default, drawn = _silhouette_share(shot, blank)
    _save(shot, tmp_path / "pinocchio_default.png")
    print(f"UR5 drawn by Pinocchio: {drawn:.2%} of the view, largest blob {share_default:.1%}")
    assert share_default < 0.95
