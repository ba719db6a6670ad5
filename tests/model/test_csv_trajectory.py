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
