"""``pd-ilc certify EXPERIMENT --payload ... --mass-scale ...``: the robust certificate."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from _plants import wrist_identification
from _toml import PAPER_TRAJECTORY, ROBOT, case_table, experiment_text, run_table

from pd_ilc.cli.main import main

EXPERIMENT = experiment_text(
    "robust",
    ROBOT,
    PAPER_TRAJECTORY,
    run_table(trials=3, duration=0.05),
    case_table("switched", law="switched"),
    case_table("fixed", law="fixed"),
    case_table("feedback", law="pd-feedback"),
)


@pytest.fixture
def experiment(tmp_path):
    path = tmp_path / "robust.toml"
    path.write_text(EXPERIMENT, encoding="utf-8")
    return path


def test_a_payload_and_a_mass_scale_range_give_the_worst_case_json_and_plot(
    experiment, tmp_path, capsys
) -> None:
    out_json, out_png = tmp_path / "r.json", tmp_path / "r.png"
    argv = ["certify", str(experiment), "--payload", "tool:0:2", "--mass-scale", "link2:0.5:1"]
    argv += ["--grid", "2", "--refine", "1", "--iterations", "8"]
    assert main([*argv, "--json", str(out_json), "--plot", str(out_png)]) == 0
    text = capsys.readouterr().out
    assert "robust certificate of 'robust' along qd over payload:tool 0 .. 2 [kg]" in text
    assert "mass-scale:link2 0.5 .. 1 [factor]" in text
    assert "case 'feedback': not certified" in text
    report = json.loads(out_json.read_text(encoding="utf-8"))
    switched = report["switched"]
    assert switched["certified"] is True and switched["bound"] == "grid only"
    assert switched["pairs"] == [0, 1] and report["fixed"]["pairs"] == [0]
    assert set(switched["worst"]) == {"payload:tool", "mass-scale:link2"}
    norms = [p["norm"] for p in switched["points"]]
    assert switched["norm"] == max(norms)
    assert len(norms) > 4  # the 2 x 2 grid and the refined points
    assert f"worst norm {switched['norm']:.6f}" in text
    assert out_png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--payload", "tool:3:1"], r"range of payload:tool is reversed: 3 \.\. 1"),
        (["--payload", "tool:1:1"], r"range of payload:tool is empty"),
        (["--payload", "tool:-1:2"], r"reaches -1 \[kg\], but a payload must be >= 0"),
        (["--payload", "tool:2"], r"expected FRAME:MIN:MAX \[kg\], e.g. tool0:0:3"),
        (["--payload", "tool:a:2"], r"MIN and MAX are numbers"),
        (["--mass-scale", "link2:0:1"], r"a mass-scale must be > 0"),
        (["--payload", "tool:0:1", "--grid", "1"], r"at least 2 values per parameter"),
        (["--identified", "i.json", "--sigma", "0"], r"standard deviations > 0 \(e.g. 2\)"),
        (["--identified", "i.json", "--sigma", "-2"], r"standard deviations > 0"),
        (["--identified", "i.json", "--sigma", "nan"], r"standard deviations > 0"),
        (["--identified", "i.json", "--sigma", "inf"], r"standard deviations > 0"),
        (["--search", "random"], r"invalid choice: 'random'"),
    ],
)
def test_bad_ranges_are_refused_while_parsing(experiment, capsys, options, message) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["certify", str(experiment), *options])
    assert exc.value.code == 2
    assert re.search(message, capsys.readouterr().err)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--payload", "gripper:0:1"], r"has no frame 'gripper'.*'tool'"),
        (["--mass-scale", "hand:0.5:1"], r"has no frame 'hand'"),
        (["--mass-scale", "base_link:0.5:1"], r"'base_link' is fixed to the world"),
        (["--sigma", "2"], r"--sigma 2 needs an identification: give --identified FILE"),
        (["--vary", "*.m"], r"--vary \*.m needs an identification: give --identified FILE"),
        (["--identified", "ident.json"], r"needs the box's half-width: give --sigma K"),
        (["--identified", "ident.json", "--sigma", "2"], r"ident.json does not exist"),
        (["--identified", ".", "--sigma", "2"], r"is a folder; give the JSON file"),
        (["--identified", "i.json", "--sigma", "2", "--payload", "tool:0:1"], r"leave out"),
        (["--payload", "tool:0:1", "--observe"], r"--observe simulates the experiment's own"),
        (["--payload", "tool:0:1", "--refine", "-1"], r"--refine must be >= 0"),
    ],
)
def test_bad_boxes_are_errors_that_name_the_fix(experiment, capsys, options, message) -> None:
    assert main(["certify", str(experiment), *options]) == 2
    err = capsys.readouterr().err
    assert err.startswith("pd-ilc certify: error: ")
    assert re.search(message, err), err


def test_an_experiment_with_a_sampled_controller_is_certified_on_its_sampled_loop(
    tmp_path, capsys
) -> None:
    controller = '\n[controller]\nfrequency = 1000.0\nhold = "zoh"\ndelay = 1\n'
    said, norms = [], []
    for name, text in (("sampled", EXPERIMENT + controller), ("continuous", EXPERIMENT)):
        path, out = tmp_path / f"{name}.toml", tmp_path / f"{name}.json"
        path.write_text(text, encoding="utf-8")
        argv = ["certify", str(path), "--payload", "tool:0:2", "--grid", "2", "--refine", "0"]
        assert main([*argv, "--case", "fixed", "--json", str(out)]) == 0
        said.append(capsys.readouterr().out)
        norms.append(json.loads(out.read_text(encoding="utf-8"))["fixed"]["norm"])
    assert "on the lifted model of the sampled joint loop: 1000 Hz, zero-order hold" in said[0]
    assert "sampled joint loop" not in said[1]
    assert norms[0] != norms[1]  # another loop, another map


UR5_EXPERIMENT = (Path(__file__).parents[2] / "examples" / "ur5.toml").read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def identified(tmp_path_factory):
    """The UR5 example with a norm-optimal case, and an identification of it (a 2 s trial)."""
    folder = tmp_path_factory.mktemp("identified")
    _, ident = wrist_identification()
    experiment = folder / "ur5.toml"
    experiment.write_text(
        UR5_EXPERIMENT
        + '[[case]]\nname = "no"\nlaw = "norm-optimal"\nlinearize = "desired"\nr = 1e-10\n',
        encoding="utf-8",
    )
    return experiment, ident.save(folder / "identification.json"), ident


def test_the_identified_box_is_searched_along_its_axes_with_the_identified_model(
    identified, tmp_path, capsys
) -> None:
    experiment, path, ident = identified
    out = tmp_path / "r.json"
    argv = ["certify", str(experiment), "--identified", str(path), "--sigma", "2"]
    argv += ["--vary", "wrist_3_link.m*", "--vary", "*.viscous", "--duration", "0.02"]
    argv += ["--iterations", "8", "--refine", "0", "--json", str(out)]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert f"over the identification {path} at +-2 sigma (10 parameters" in text
    assert "axes search" in text
    assert "case 'ur5' (law ur5, model none (the law's update takes no model)): 22 plants" in text
    assert "case 'no' (law no, model ur5(identified) (the identified robot)): 22 plants" in text
    assert re.search(r"inertial:wrist_3_link.m \[kg\] +0.28\d+ +0.28\d+ +\d\.\d{6} +\d", text)
    document = json.loads(out.read_text())
    i = ident.parameter_names.index("wrist_3_link.m")
    low, high = ident.estimate[i] - 2 * ident.std[i], ident.estimate[i] + 2 * ident.std[i]
    for name in ("ur5", "no"):
        case = document[name]
        assert case["search"] == "axes" and case["bound"] == "axes and worst vertex only"
        assert len(case["points"]) == 22
        (mass,) = [p for p in case["parameters"] if p["target"] == "wrist_3_link.m"]
        assert mass["low"] == pytest.approx(low, rel=1e-14)
        assert mass["high"] == pytest.approx(high, rel=1e-14)
    assert document["no"]["model"] == "ur5(identified) (the identified robot)"


def test_an_unphysical_identified_box_is_one_line_naming_the_fix(identified, capsys) -> None:
    experiment, path, _ = identified
    argv = ["certify", str(experiment), "--identified", str(path), "--sigma", "3"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert re.search(r"wrist_3_link's inertial parameters at 3 sigma are no physical body", err)
    assert "lower sigma (--sigma) to below" in err


def test_a_file_that_is_no_identification_is_one_line(experiment, tmp_path, capsys) -> None:
    other = tmp_path / "other.json"
    other.write_text('{"format": "something-else"}', encoding="utf-8")
    argv = ["certify", str(experiment), "--identified", str(other), "--sigma", "2"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a pd-ilc identification" in err


def test_curvature_bounds_the_norm_between_the_grid_points(experiment, tmp_path, capsys) -> None:
    out = tmp_path / "r.json"
    argv = ["certify", str(experiment), "--payload", "tool:0:2", "--case", "fixed"]
    assert main([*argv, "--grid", "3", "--refine", "0", "--curvature", "--json", str(out)]) == 0
    said = capsys.readouterr().out
    fixed = json.loads(out.read_text(encoding="utf-8"))["fixed"]
    assert fixed["bound"] == "curvature estimate"
    assert fixed["bound_norm"] >= fixed["norm"]
    assert f"norm <= {fixed['bound_norm']:.6f}" in said and "[1/kg^2]" in said
    # the axis search has no second differences to estimate a curvature from
    assert main([*argv, "--search", "axes", "--curvature"]) == 2
    assert "needs the grid search" in capsys.readouterr().err
