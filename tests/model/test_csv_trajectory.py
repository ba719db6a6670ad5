"""CSV trajectories: columns by joint name, errors that name the line (csv_trajectory)."""

from __future__ import annotations

import numpy as np
import pytest

from pd_ilc.errors import ConfigError, ShapeError
from pd_ilc.model.csv_trajectory import load_csv_trajectory


def test_csv_columns_by_joint_name_and_bad_cells_name_the_line(tmp_path):
    path = tmp_path / "w.csv"
    path.write_text("# waypoints\nt, b, a\n0, 0, 1\n1, 2, 3\n2, 0, 1\n", encoding="utf-8")
    traj = load_csv_trajectory(path, joint_names=["a", "b"])
    q, _, _ = traj.evaluate(np.array([1.0]))
    np.testing.assert_allclose(q, [[3.0, 2.0]])
    with pytest.raises(ShapeError, match=r"no column for joints \['c'\]"):
        load_csv_trajectory(path, joint_names=["a", "c"])
    path.write_text("t, a\n0, 0\n1, x\n2, 1\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"line 3, column 'a': 'x' is not a number"):
        load_csv_trajectory(path)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "t, a\n0, 0\n# a comment\n1, nan\n2, 1\n",
            r"w\.csv, line 4, column 'a': 'nan' is not finite; every time and joint value must",
        ),
        (
            "t, a\n0, 0\n1, inf\n2, 1\n",
            r"w\.csv, line 3, column 'a': 'inf' is not finite",
        ),
        (
            "t, a\n0, 0\n0.5, 1\n0.5, 2\n2, 1\n",
            r"w\.csv, line 4: time 0\.5 s is not after 0\.5 s \(line 3\); the rows' times must "
            r"strictly increase",
        ),
        (
            "t, a\n0, 0\n0.7, 1\n# later\n0.5, 2\n2, 1\n",
            r"w\.csv, line 5: time 0\.5 s is not after 0\.7 s \(line 3\)",
        ),
    ],
)
def test_bad_rows_name_the_line_without_numpy_reprs(tmp_path, text, message):
    path = tmp_path / "w.csv"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError, match=message) as info:
        load_csv_trajectory(path)
    assert "np." not in str(info.value) and "array(" not in str(info.value)
