"""URDF generators and trajectories shared by the generic-arm tests (not a test module)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pd_ilc.model.trajectory import SumOfSines


def chain_urdf(path: Path, n: int, *, joint_type: str = "revolute", extra: str = "") -> Path:
    """An n-link serial chain alternating y/z axes, 0.1 m links of 1 kg."""
    parts = ['<robot name="chain">', '<link name="base"/>']
    parent = "base"
    limit = '<limit lower="-3" upper="3" effort="100" velocity="10"/>'
    for i in range(n):
        axis = "0 1 0" if i % 2 == 0 else "0 0 1"
        kind = joint_type if i == 0 else "revolute"
        lim = limit if kind in ("revolute", "prismatic") else ""
        parts.append(
            f'<joint name="j{i}" type="{kind}">'
            f'<parent link="{parent}"/><child link="l{i}"/>'
            f'<origin xyz="0 0 {0.1 if i else 0}"/><axis xyz="{axis}"/>{lim}</joint>'
        )
        parts.append(
            f'<link name="l{i}"><inertial><origin xyz="0 0 0.05"/><mass value="1"/>'
            '<inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/>'
            "</inertial></link>"
        )
        parent = f"l{i}"
    parts.append(extra)
    parts.append("</robot>")
    path.write_text("\n".join(parts), encoding="utf-8")
    return path


def smooth_motion(offsets, amplitude: float = 0.4, period: float = 5.0) -> SumOfSines:
    """One sinusoid per joint about ``offsets`` [rad], staggered phases."""
    offsets = np.asarray(offsets, dtype=float)
    nv = offsets.size
    return SumOfSines(
        amplitudes=np.full((nv, 1), amplitude),
        frequencies=np.full((nv, 1), 2 * np.pi / period),
        phases=np.linspace(0.0, np.pi, nv)[:, None],
        offsets=offsets,
    )


def continuous_paper_urdf(path: Path) -> Path:
    """The paper's arm with both joints continuous (nq = 4, nv = 2), written to ``path``."""
    from pd_ilc.model.robot import bundled_urdf_path

    text = bundled_urdf_path("paper").read_text().replace('type="revolute"', 'type="continuous"')
    path.write_text(text)
    return path


def tree_urdf(path: Path) -> Path:
    """A branched arm whose joints MuJoCo orders differently from Pinocchio."""

    def link(name):
        return (
            f'<link name="{name}"><inertial><origin xyz="0.02 0 0.05"/><mass value="1"/>'
            '<inertia ixx="2e-3" iyy="1e-3" izz="1.5e-3" ixy="0" ixz="0" iyz="0"/>'
            "</inertial></link>"
        )

    def joint(name, parent, child, axis, xyz):
        return (
            f'<joint name="{name}" type="revolute"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{xyz}" rpy="0.1 0.2 0.3"/>'
            f'<axis xyz="{axis}"/><limit lower="-3" upper="3" effort="5" velocity="10"/>'
            "</joint>"
        )

    parts = [
        '<robot name="tree"><link name="base"/>',
        *(link(n) for n in ("root", "left", "left2", "right")),
        joint("z_right", "root", "right", "1 0 0", "0 0.1 0"),
        joint("y_left", "root", "left", "0 0 1", "0 -0.1 0"),
        joint("x_root", "base", "root", "0 1 0", "0 0 0.1"),
        joint("w_left2", "left", "left2", "0 1 0", "0 0 0.1"),
        "</robot>",
    ]
    path.write_text("\n".join(parts), encoding="utf-8")
    return path
