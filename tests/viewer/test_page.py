"""The learning page in headless Chromium: scene beside the errors, controls inside the page.

One browser for the module; each page is opened once and driven through ``window.pdIlc``
and its own controls (the trial picker is a <select>).
"""

from __future__ import annotations

import contextlib
import io
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from _browser import file_page, screenshot

import pd_ilc
from pd_ilc.cli.main import main
from pd_ilc.viewer import export_html, learning_page, load_visual_robot, notebook_html
from pd_ilc.viewer.robot import robot_for_history

pytestmark = pytest.mark.slow  # each test drives pages in headless Chromium

VIEWPORT = {"width": 1000, "height": 520}
ARM_JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
FINGERS = {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}


@contextlib.contextmanager
def opened(browser, path: Path):
    """The learning page, once its scene is ready: yields (page, errors, foreign requests)."""
    with file_page(browser, path, VIEWPORT) as (page, errors, foreign):
        page.wait_for_function("window.pdIlc && window.pdIlc.ready")
        yield page, errors, foreign


def changed(a: np.ndarray, b: np.ndarray, threshold: int = 40) -> float:
    return float((np.abs(a - b).sum(axis=2) > threshold).mean())


def scene_box(page) -> tuple[int, int, int, int]:
    box = page.eval_on_selector("#meshcat-pane", "e => e.getBoundingClientRect().toJSON()")
    return int(box["x"]), int(box["y"]), int(box["width"]), int(box["height"])


def node_poses(page, names: list[str]) -> dict[str, np.ndarray]:
    """(4, 4) poses of arm nodes under /meshcat/pd_ilc/arm, as the page holds them."""
    js = """names => names.map(n => {
        const o = pdIlc.viewer.scene_tree.find(["meshcat", "pd_ilc", "arm", n]).object;
        o.updateMatrix();
        return o.matrix.elements;
    })"""
    mats = page.evaluate(js, names)
    return {n: np.array(m).reshape(4, 4).T for n, m in zip(names, mats, strict=True)}


def test_the_learning_page_plays_picks_trials_and_follows_the_cursor(
    results_dir, tmp_path, browser
):
    out = tmp_path / "page.html"
    with contextlib.redirect_stdout(io.StringIO()) as printed:
        assert main(["export-html", str(results_dir), str(out)]) == 0
    assert f"wrote {out}" in printed.getvalue()
    history = pd_ilc.History.load(results_dir / "switched")
    robot = robot_for_history(history)
    with opened(browser, out) as (page, errors, foreign):
        state = page.evaluate("({trial: pdIlc.trial, n: pdIlc.nTrials, playing: pdIlc.playing})")
        assert state == {"trial": 0, "n": 3, "playing": True}
        # the cursor follows the animation: time and cursor advance together
        page.evaluate("pdIlc.pause(), pdIlc.setSpeed(0.5), pdIlc.seek(0.1), pdIlc.play()")
        page.wait_for_timeout(200)
        a = page.evaluate("({t: pdIlc.time, x: pdIlc.cursorX})")
        page.wait_for_timeout(400)
        b = page.evaluate("({t: pdIlc.time, x: pdIlc.cursorX})")
        assert b["t"] > a["t"] and b["x"] > a["x"]
        drawn, x_state = page.evaluate(
            "[+document.getElementById('pd-ilc-cursor').getAttribute('x1'), pdIlc.cursorX]"
        )
        assert drawn == pytest.approx(x_state, abs=1e-6)
        # pause at a sample time: the arm and the cursor show that time
        page.click("#pd-ilc-play")
        assert page.evaluate("pdIlc.playing") is False
        page.evaluate("pdIlc.setTrial(0), pdIlc.seek(0.6)")  # (a slow machine may be past 0)
        hud0 = page.text_content("#pd-ilc-hud")
        shot0 = screenshot(page)
        names = [n.rsplit("/", 1)[1] for n in learning_page(history, robot)[1].nodes]
        q = np.array([np.interp(0.6, history.t, history.trials[0].result.q[:, i]) for i in (0, 1)])
        expected = robot.placements(q)[0]
        poses = node_poses(page, names)
        for name in names:
            g = int(name.split("_", 1)[0])
            np.testing.assert_allclose(poses[name], expected[g], atol=1e-5)
        x_expected = 48 + 0.6 / float(history.t[-1]) * 336  # the plot's frame, in SVG units
        assert page.evaluate("pdIlc.cursorX") == pytest.approx(x_expected, abs=1e-6)
        # the trial picker changes the shown trial: state, heads-up line, picture
        page.select_option("#pd-ilc-trial", "2")
        assert page.evaluate("({trial: pdIlc.trial, t: pdIlc.time})") == {"trial": 2, "t": 0.6}
        hud2 = page.text_content("#pd-ilc-hud")
        shot2 = screenshot(page)
        x, y, w, h = scene_box(page)
        scene_changed = changed(shot0[y : y + h, x : x + w], shot2[y : y + h, x : x + w])
        panel_changed = changed(shot0[:, x + w :], shot2[:, x + w :])
        q2 = history.trials[2].result.q
        q2 = np.array([np.interp(0.6, history.t, q2[:, i]) for i in (0, 1)])
        poses2 = node_poses(page, names)
        moved = max(
            np.abs(poses2[n][:3, 3] - robot.placements(q2)[0][int(n[:2])][:3, 3]).max()
            for n in names
        )
        speed = page.evaluate("pdIlc.setSpeed(2), pdIlc.play(), pdIlc.speed")
        page.wait_for_timeout(300)
        after = page.evaluate("({t: pdIlc.time, playing: pdIlc.playing})")
        share, gap = _framed(page)
    assert errors == [] and foreign == []
    print(f"the paper's arm spans {share:.0%} of the scene, {gap} px from its edge")
    assert share > 0.4 and gap >= 3
    assert "trial 0/2" in hud0 and "t 0.60 s" in hud0 and "max|e|" in hud0 and "beta" in hud0
    assert "trial 2/2" in hud2 and "beta 4.00" in hud2
    assert scene_changed > 0.002, scene_changed  # trial 0 lags the desired motion by far
    assert panel_changed > 0.01, panel_changed  # its error curve and marker
    assert moved < 1e-5
    assert speed == 2 and after["playing"] and after["t"] > 0.6


def _panda_history() -> tuple[pd_ilc.History, pd_ilc.RobotModel]:
    robot = pd_ilc.load_robot("panda", joints=ARM_JOINTS, locked=FINGERS)
    offsets = np.array([0.0, -0.4, 0.0, -2.0, 0.0, 1.6, 0.8])
    traj = pd_ilc.SumOfSines(
        amplitudes=np.full(7, 0.1), frequencies=np.full(7, 2.0), offsets=offsets
    )
    law = pd_ilc.SwitchedPDLaw(kp0=np.full(7, 200.0), kd0=np.full(7, 20.0))
    return pd_ilc.run_ilc(robot, traj, law, n_trials=1, duration=0.2, dt=2e-3), robot


def _ur5_history() -> pd_ilc.History:
    robot = pd_ilc.load_robot("ur5")
    offsets = np.array([0.0, -1.3, 1.6, -1.8, -1.6, 0.0])
    traj = pd_ilc.SumOfSines(
        amplitudes=np.full(6, 0.3), frequencies=np.full(6, np.pi), offsets=offsets
    )
    law = pd_ilc.SwitchedPDLaw(
        kp0=np.array([300, 300, 150, 30, 30, 10.0]), kd0=np.array([30, 30, 15, 3, 3, 1.0])
    )
    return pd_ilc.run_ilc(robot, traj, law, n_trials=6, duration=2.0, dt=2e-3, name="ur5")


def _framed(page) -> tuple[float, int]:
    """How much of the scene pane the drawing spans (the larger of its box's width and height
    over the pane's), and its smallest gap to the pane's edge [px]."""
    x, y, w, h = scene_box(page)
    with_arm = screenshot(page)[y : y + h, x : x + w]
    page.evaluate(
        "pdIlc.viewer.scene_tree.find(['meshcat']).object.visible = false, pdIlc.viewer.render()"
    )
    page.wait_for_timeout(100)
    blank = screenshot(page)[y : y + h, x : x + w]
    rows, cols = np.nonzero(np.abs(with_arm - blank).sum(axis=2) > 40)
    gap = min(rows.min(), cols.min(), h - 1 - rows.max(), w - 1 - cols.max())
    span = max((rows.max() - rows.min() + 1) / h, (cols.max() - cols.min() + 1) / w)
    return float(span), int(gap)


def test_ur5_page_is_lean_and_the_ghost_shares_the_arm_meshes(tmp_path, browser):
    history = _ur5_history()
    out = export_html(history, tmp_path / "ur5.html")
    size = out.stat().st_size
    print(f"UR5 learning page (6 trials of 2 s): {size / 1e6:.2f} MB")
    assert size <= 5e6  # the meshes travel once, as binary triangles (was 19.3 MB)
    with opened(browser, out) as (page, errors, _):
        shared = page.evaluate(
            """() => { const t = pdIlc.viewer.scene_tree, r = ["meshcat", "pd_ilc"];
            const arm = t.find(r.concat(["arm"])), ghost = t.find(r.concat(["ghost"]));
            return Object.keys(arm.children).map(n => {
                const a = arm.children[n].find(["shape", "<object>"]).object;
                const g = ghost.children[n].find(["shape", "<object>"]).object;
                return [a.geometry.uuid === g.geometry.uuid, a.material !== g.material];
            }); }"""
        )
        page.evaluate("pdIlc.pause(), pdIlc.seek(1.0)")
        share, gap = _framed(page)
    assert errors == []
    assert len(shared) == 7 and all(same and own for same, own in shared)
    print(f"UR5 spans {share:.0%} of the scene, {gap} px from its edge")
    assert share > 0.4 and gap >= 3  # the camera frames the arm, whole


def test_locked_fingers_are_drawn_at_their_value_and_the_panda_is_framed(tmp_path, browser):
    history, robot = _panda_history()
    visual = load_visual_robot(robot)
    page_text, info = learning_page(history, visual)
    out = tmp_path / "panda.html"
    out.write_text(page_text, encoding="utf-8")
    names = [n.rsplit("/", 1)[1] for n in info.nodes]
    hand = next(n for n in names if n.endswith("panda_hand_0"))
    fingers = [n for n in names if "finger" in n]
    with opened(browser, out) as (page, errors, _):
        page.evaluate("pdIlc.pause(), pdIlc.seek(0.1)")
        poses = node_poses(page, [hand, *fingers])
        share, gap = _framed(page)
    assert errors == []
    opening = [np.linalg.solve(poses[hand], poses[f])[:3, 3] for f in fingers]
    # each finger slides 0.02 m along the hand's y axis (0.0584 m in front of the hand)
    np.testing.assert_allclose(sorted(o[1] for o in opening), [-0.02, 0.02], atol=1e-6)
    np.testing.assert_allclose([o[2] for o in opening], [0.0584, 0.0584], atol=1e-6)
    # a history that records its locked joints is drawn with them
    recorded = dict(history.metadata["robot"], locked=FINGERS)
    again = replace(history, metadata={**history.metadata, "robot": recorded})
    q = robot_for_history(again).configuration(history.qd[0])
    np.testing.assert_array_equal(q[-2:], [0.02, 0.02])
    print(f"Panda spans {share:.0%} of the scene, {gap} px from its edge")
    assert share > 0.4 and gap >= 3


def test_the_page_inline_in_jupyter(paper_history, tmp_path, browser):
    cell = notebook_html(paper_history, height=400)
    text = cell.data
    assert text.startswith("<div") and "<iframe srcdoc=" in text and "height: 400px" in text
    assert 'sandbox="allow-scripts"' in text and "pd-ilc-data" in text
    assert '"' not in text.split('srcdoc="', 1)[1].split('" style=', 1)[0]
    host = tmp_path / "notebook.html"  # the cell's HTML as Jupyter puts it in its page
    host.write_text(f"<html><body><p>a cell</p>{text}</body></html>", encoding="utf-8")
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(f"pageerror: {e}"))
    page.goto(host.resolve().as_uri(), wait_until="load")
    frame = page.frames[1]
    frame.wait_for_function("window.pdIlc && window.pdIlc.ready")
    frame.evaluate("pdIlc.setTrial(2)")
    state = frame.evaluate("({trial: pdIlc.trial, n: pdIlc.nTrials})")
    context.close()
    assert errors == [] and state == {"trial": 2, "n": 3}
