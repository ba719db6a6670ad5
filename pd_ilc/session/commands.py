"""A trial's command for a real arm (CSV and NPZ, with a checksum), and its safety checks.

Command j tells the robot what to run in trial j: the time grid ``t`` (n,) [s], the desired
motion ``qd``, ``dqd`` on it (n, nv) [rad, rad/s] (the robot runs its PD on them), the
trial's gains ``kp``, ``kd`` (nv, nv) [N m/rad, N m s/rad], the feedforward ``tff`` (n, nv)
[N m] to add to the PD, the start state ``q0``, ``dq0`` (nv,), the joint names and the arm's
joint controller it was checked for (its rate, hold and delay,
:class:`~pd_ilc.model.controller.JointController`). How the robot replays the feedforward
follows from the controller (:func:`feedforward_hold`): a ``hold = "zoh"`` controller holds
each tick's sample ``tff(t_i)`` until the next tick, as it holds its PD's torque; a command
without a sampled controller (a continuous one, or a command written before commands stated
it) replays it linearly between grid times. Its ``sha256`` (:func:`command_sha256`) covers
all of these and the trial index; a log must copy it (``# command = ...``), so a log of
another command is refused. A session writes each command twice, in the same folder:

- ``commands/trial_0003.npz``: the arrays, and ``trial``, ``sha256``, ``joint_names``,
  ``torque_limit``, ``max_torque_rate``, ``controller`` and ``projection`` (JSON; read
  with ``allow_pickle=False``);
- ``commands/trial_0003.csv``: a commented header (``# pd-ilc command``,
  ``# trial = 3``, ``# command = <sha256>``, the gains, limits, the controller, what the
  projection did, the feedforward's hold and units as JSON) and the
  columns ``t, qd_<joint>..., dqd_<joint>..., tff_<joint>...`` (17 significant digits:
  the CSV gives back the NPZ's values bit for bit, and the same checksum).

Hardware safety (:func:`check_feedforward`), before a command is written: |tff| within the
torque limits, and |d tff/dt| within a stated bound (default :func:`default_torque_rate`:
the full effort range, -limit to +limit, in :data:`RATE_TIME` = 10 ms). The feedforward is
what the robot adds to its PD during the trial, so before the trial it adds none: the step
from zero to the first sample ``tff(0)`` is bounded like the others, over the grid's first
interval (:data:`FEEDFORWARD_BEFORE`). A violation is refused, naming the joint, the time,
the value and the limit, unless the session projects commands (``[session] clip =
true``): then the command is the nearest one (2-norm per joint) within both bounds
(:func:`pd_ilc.ilc.feasible.project_command`; a sample clip would break the rate bound at a
clipped edge), and the command records by how much (:func:`projection_report`, the
command's ``projection``).
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validation import FloatArray, frozen
from ..errors import ConfigError
from ..ilc.feasible import ON_BOUND, project_command
from ..model.controller import JointController

COMMAND_FORMAT = "pd-ilc command"
#: The default rate bound goes from zero to the full torque limit in this time [s].
RATE_TIME = 0.01
#: The feedforward the robot adds before the trial starts [N m]: none.
FEEDFORWARD_BEFORE = 0.0
_ARRAYS = ("t", "qd", "dqd", "kp", "kd", "feedforward", "q0", "dq0")
_LIMITS = ("torque_limit", "max_torque_rate")


def feedforward_hold(controller: JointController | None) -> str:
    """How the robot replays a command's feedforward between grid times, in words.

    A sampled (``hold = "zoh"``) controller holds the feedforward's sample at each tick until
    the next tick; without one (a continuous controller, or a command written before
    commands stated their controller) it is linear between grid times.
    """
    if controller is not None and controller.sampled:
        return (
            f"zoh: each tick's sample tff(t_i) held until the next tick ({controller.frequency:g}"
            f" Hz, acting {controller.delay} ticks after it is read, as the PD's torque)"
        )
    return "linear between grid times"


def default_torque_rate(torque_limit: ArrayLike) -> FloatArray:
    """The default bound on |d tff/dt| [N m/s]: each joint's full effort range in 10 ms.

    From -limit to +limit in :data:`RATE_TIME`: 2 limit / 0.01 s (30000 N m/s for a UR5's
    150 N m joints). The switched law on ``examples/ur5.toml`` (2 s) needs up to 24000 N m/s
    there, at the start of its later trials (the in-process loop's applied torque).
    """
    return frozen(2.0 * np.asarray(torque_limit, dtype=np.float64) / RATE_TIME)


@dataclass(frozen=True, eq=False)
class Command:
    """Trial ``trial``'s command (arrays read-only, time-major).

    Attributes:
        trial: the trial index j.
        t: (n,) time grid [s].
        qd: (n, nv) desired angles [rad].
        dqd: (n, nv) desired speeds [rad/s].
        kp: (nv, nv) position gain [N m/rad].
        kd: (nv, nv) velocity gain [N m s/rad].
        feedforward: (n, nv) torque added to the PD [N m].
        q0: (nv,) start angles [rad].
        dq0: (nv,) start speeds [rad/s].
        joint_names: the joints, in the columns' order.
        beta: the trial's gain scale (provenance).
        torque_limit: (nv,) the limits the feedforward was checked against [N m].
        max_torque_rate: (nv,) the bound on |d tff/dt| it was checked against [N m/s].
        clipped: what the projection on the limits changed ("" if nothing).
        projection: how much of the feedforward sits on a limit and what projecting it
            moved (:func:`projection_report`, JSON-able), or None (a command written
            before commands stated it).
        controller: the arm's joint controller the command was checked for (its rate, hold
            and delay), or None (a command written before commands stated it: continuous).
        sha256: the checksum of the command (computed).
    """

    trial: int
    t: FloatArray
    qd: FloatArray
    dqd: FloatArray
    kp: FloatArray
    kd: FloatArray
    feedforward: FloatArray
    q0: FloatArray
    dq0: FloatArray
    joint_names: tuple[str, ...]
    beta: float = 1.0
    torque_limit: FloatArray | None = None
    max_torque_rate: FloatArray | None = None
    clipped: str = ""
    controller: JointController | None = None
    projection: dict[str, Any] | None = None
    sha256: str = field(init=False)

    def __post_init__(self) -> None:
        for name in (*_ARRAYS, *_LIMITS):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, frozen(np.array(value, dtype=np.float64)))
        object.__setattr__(self, "joint_names", tuple(str(n) for n in self.joint_names))
        object.__setattr__(self, "trial", int(self.trial))
        if self.projection is not None:  # a copy, JSON-able (it is written as JSON)
            object.__setattr__(self, "projection", json.loads(json.dumps(self.projection)))
        if self.controller is not None and not isinstance(self.controller, JointController):
            raise ConfigError(
                "command controller must be a JointController (e.g. JointController(1000.0, "
                f'"zoh", 1)) or None, got {self.controller!r:.80}',
                name="controller",
                value=self.controller,
            )
        n, nv = self.t.size, len(self.joint_names)
        shapes: dict[str, tuple[int, ...]] = {"qd": (n, nv), "dqd": (n, nv), "kp": (nv, nv)}
        shapes.update({"feedforward": (n, nv), "kd": (nv, nv), "q0": (nv,), "dq0": (nv,)})
        for name, shape in shapes.items():
            if getattr(self, name).shape != shape:
                raise ConfigError(
                    f"command {name} has shape {getattr(self, name).shape}, expected {shape}",
                    name=name,
                    value=getattr(self, name).shape,
                )
        object.__setattr__(self, "sha256", command_sha256(self))

    @property
    def nv(self) -> int:
        """Number of joints."""
        return len(self.joint_names)

    @property
    def feedforward_hold(self) -> str:
        """How the robot replays the feedforward between grid times (:func:`feedforward_hold`)."""
        return feedforward_hold(self.controller)


def command_sha256(command: Command) -> str:
    """SHA-256 of what the robot runs: trial index, joint names, controller and the arrays.

    The controller and the feedforward's hold enter only when a controller is stated, so
    that a command written before commands stated it keeps its checksum.
    """
    digest = hashlib.sha256()
    digest.update(json.dumps([COMMAND_FORMAT, command.trial, list(command.joint_names)]).encode())
    if command.controller is not None:
        stated = [command.controller.describe(), command.feedforward_hold]
        digest.update(json.dumps(["controller", *stated]).encode())
    for name in _ARRAYS:
        array = np.ascontiguousarray(getattr(command, name), dtype="<f8")
        digest.update(f"{name}{array.shape}".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


def check_feedforward(
    feedforward: ArrayLike,
    t: FloatArray,
    joint_names: Sequence[str],
    *,
    torque_limit: ArrayLike,
    max_torque_rate: ArrayLike,
    clip: bool = False,
    trial: int = 0,
) -> tuple[FloatArray, str]:
    """Check a feedforward against the hardware's limits; project it on them only if asked.

    Args:
        feedforward: (n, nv) [N m].
        t: (n,) the grid [s].
        joint_names: the joints (for messages).
        torque_limit: (nv,) |tff| <= torque_limit [N m].
        max_torque_rate: (nv,) |d tff/dt| <= max_torque_rate [N m/s] (between grid times,
            and from zero before the trial to the first sample over the first interval).
        clip: replace the feedforward by the nearest one (2-norm per joint) within both
            bounds (:func:`~pd_ilc.ilc.feasible.project_command`) instead of refusing it.
        trial: the trial (for messages).

    Returns:
        The feedforward (projected, with ``clip``) and what the projection changed, joint
        by joint ("" if nothing).

    Raises:
        ConfigError: a sample is beyond a limit and ``clip`` is False (the first one: its
            joint, time, value and limit).
    """
    u = np.array(feedforward, dtype=np.float64)
    limit = np.asarray(torque_limit, dtype=np.float64)
    rate = np.asarray(max_torque_rate, dtype=np.float64)
    before = np.full(u.shape[1], FEEDFORWARD_BEFORE)
    if clip:
        projected = project_command(u, t, limit, rate, before=before, joint_names=joint_names)
        return np.array(projected.command), projected.note(joint_names)
    dt = np.diff(t)
    over = np.abs(u) > limit
    if over.any():
        k, i = _first(over)
        raise ConfigError(
            f"trial {trial}'s feedforward on joint {joint_names[i]!r} is {u[k, i]:.6g} N m "
            f"at t = {t[k]:.6g} s, beyond its torque limit {limit[i]:.6g} N m; nothing was "
            "written. Lower the gains or raise [run] torque_limit, or let the session project "
            "it on the limits ([session] clip = true)",
            name="torque_limit",
            value=float(u[k, i]),
        )
    first = np.abs(u[0] - before) / dt[0]
    fast_start = first > rate * (1 + 1e-12)
    if fast_start.any():
        i = int(np.argmax(fast_start))
        raise ConfigError(
            f"trial {trial}'s feedforward on joint {joint_names[i]!r} starts at {u[0, i]:.6g} "
            f"N m at t = {t[0]:.6g} s, from zero before the trial (the robot adds none then): "
            f"{first[i]:.6g} N m/s over the first {dt[0]:.6g} s, beyond the bound "
            f"{rate[i]:.6g} N m/s; nothing was written. Raise [session] max_torque_rate, or "
            "let the session project it on the limits ([session] clip = true)",
            name="max_torque_rate",
            value=float(first[i]),
        )
    speed = np.abs(np.diff(u, axis=0)) / dt[:, None]
    fast = speed > rate * (1 + 1e-12)
    if fast.any():
        k, i = _first(fast)
        raise ConfigError(
            f"trial {trial}'s feedforward on joint {joint_names[i]!r} changes at "
            f"{speed[k, i]:.6g} N m/s between t = {t[k]:.6g} and {t[k + 1]:.6g} s, beyond "
            f"the bound {rate[i]:.6g} N m/s; nothing was written. Lower the gains, raise "
            "[session] max_torque_rate, or let the session project it on the limits "
            "([session] clip = true)",
            name="max_torque_rate",
            value=float(speed[k, i]),
        )
    return u, ""


def projection_report(
    law: ArrayLike,
    written: ArrayLike,
    t: FloatArray,
    *,
    torque_limit: ArrayLike,
    max_torque_rate: ArrayLike,
) -> dict[str, Any]:
    """How much of a written command sits on a limit, and what projecting it moved (JSON).

    Args:
        law: (n, nv) the feedforward the law gave [N m].
        written: (n, nv) the command written (``law`` itself, or its projection) [N m].
        t: (n,) the grid [s].
        torque_limit: (nv,) [N m].
        max_torque_rate: (nv,) [N m/s].

    Returns:
        ``projected`` (whether any sample moved), per joint ``moved`` (the largest change
        [N m]), ``distance`` (its 2-norm [N m]), ``at_limit`` (samples on the torque
        limit), ``at_rate`` (steps on the rate bound, the one from zero into the first
        sample included), and ``limit_fraction``, ``rate_fraction`` (those as shares of
        the samples and of the steps).
    """
    u, x = np.asarray(law, dtype=np.float64), np.asarray(written, dtype=np.float64)
    limit = np.asarray(torque_limit, dtype=np.float64)
    rate = np.asarray(max_torque_rate, dtype=np.float64)
    change = np.abs(x - u)
    steps = np.diff(np.vstack([np.full(x.shape[1], FEEDFORWARD_BEFORE), x]), axis=0)
    dt = np.diff(t)
    dt = np.concatenate([dt[:1], dt])[:, None]
    on_limit = np.sum(np.abs(x) >= limit * (1 - ON_BOUND), axis=0)
    on_rate = np.sum(np.abs(steps) >= rate * dt * (1 - ON_BOUND), axis=0)
    return {
        "projected": bool(np.any(change > 0.0)),
        "moved": change.max(axis=0).tolist(),
        "distance": np.sqrt(np.sum(change**2, axis=0)).tolist(),
        "at_limit": [int(c) for c in on_limit],
        "at_rate": [int(c) for c in on_rate],
        "limit_fraction": (on_limit / x.shape[0]).tolist(),
        "rate_fraction": (on_rate / steps.shape[0]).tolist(),
    }


def _first(mask: np.ndarray) -> tuple[int, int]:
    """(sample, joint) of the earliest True (the first joint at that time)."""
    k, i = np.argwhere(mask)[0]
    return int(k), int(i)


# -- files --------------------------------------------------------------------------------


def command_npz(command: Command) -> bytes:
    """The NPZ file of a command, as bytes."""
    arrays: dict[str, Any] = {name: getattr(command, name) for name in _ARRAYS}
    for name in _LIMITS:
        if getattr(command, name) is not None:
            arrays[name] = getattr(command, name)
    arrays["trial"] = np.array(command.trial)
    arrays["beta"] = np.array(command.beta, dtype=np.float64)
    arrays["joint_names"] = np.array(command.joint_names, dtype=np.str_)
    arrays["sha256"] = np.array(command.sha256, dtype=np.str_)
    arrays["clipped"] = np.array(command.clipped, dtype=np.str_)
    if command.controller is not None:
        arrays["controller"] = np.array(json.dumps(command.controller.describe()), dtype=np.str_)
    if command.projection is not None:
        arrays["projection"] = np.array(json.dumps(command.projection), dtype=np.str_)
    buffer = io.BytesIO()
    np.savez(buffer, allow_pickle=False, **arrays)
    return buffer.getvalue()


def command_csv(command: Command) -> str:
    """The CSV file of a command (header comments, then one row per grid time)."""

    def js(a: FloatArray | None) -> str:
        return json.dumps(None if a is None else a.tolist())

    names = command.joint_names
    lines = [
        f"# {COMMAND_FORMAT}",
        f"# trial = {command.trial}",
        f"# command = {command.sha256}",
        f"# joints = {json.dumps(list(names))}",
        f"# beta = {command.beta!r}",
        f"# kp = {js(command.kp)}  [N m/rad]",
        f"# kd = {js(command.kd)}  [N m s/rad]",
        f"# q0 = {js(command.q0)}  [rad]",
        f"# dq0 = {js(command.dq0)}  [rad/s]",
        f"# torque_limit = {js(command.torque_limit)}  [N m]",
        f"# max_torque_rate = {js(command.max_torque_rate)}  [N m/s]",
        f"# clipped = {json.dumps(command.clipped)}",
        *(
            []
            if command.projection is None
            else [f"# projection = {json.dumps(command.projection)}"]
        ),
        *(
            []
            if command.controller is None
            else [f"# controller = {json.dumps(command.controller.describe())}"]
        ),
        f"# tff hold = {json.dumps(command.feedforward_hold)}",
        "# units: t [s], qd [rad], dqd [rad/s], tff [N m] (torque added to the PD)",
        "# log this trial with '# trial' and '# command' copied, then the header",
        "# t, q_<joint>..., dq_<joint>..., tau_<joint>... (the applied torque)",
        ", ".join(
            ["t"] + [f"{p}_{n}" for p in ("qd", "dqd", "tff") for n in names],
        ),
    ]
    table = np.column_stack([command.t, command.qd, command.dqd, command.feedforward])
    lines.extend(",".join(repr(x) for x in row) for row in table.tolist())
    return "\n".join(lines) + "\n"


def read_command(path: str | Path) -> Command:
    """Read a command file (``.npz`` or ``.csv``) and verify its checksum.

    Raises:
        ConfigError: the file cannot be read, is not a pd-ilc command, or does not match
            its checksum (altered).
    """
    file = Path(path)
    try:
        if file.suffix == ".npz":
            command, recorded = _read_npz(file)
        else:
            command, recorded = _read_csv(file)
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(
            f"{file} is not a readable pd-ilc command ({type(exc).__name__}: {exc}); use the "
            "file the session wrote",
            name="command",
            value=str(file),
        ) from None
    if command.sha256 != recorded:
        raise ConfigError(
            f"{file} does not match its checksum ({command.sha256[:16]}... != "
            f"{recorded[:16]}...): it was altered; use the file the session wrote",
            name="command",
            value=str(file),
        )
    return command


def _read_npz(file: Path) -> tuple[Command, str]:
    with open(file, "rb") as fh, np.load(fh, allow_pickle=False) as npz:
        a = {k: np.array(npz[k]) for k in npz.files}
    command = Command(
        trial=int(a["trial"]),
        t=a["t"],
        qd=a["qd"],
        dqd=a["dqd"],
        kp=a["kp"],
        kd=a["kd"],
        feedforward=a["feedforward"],
        q0=a["q0"],
        dq0=a["dq0"],
        joint_names=tuple(str(n) for n in a["joint_names"]),
        beta=float(a["beta"]),
        torque_limit=a.get("torque_limit"),
        max_torque_rate=a.get("max_torque_rate"),
        clipped=str(a["clipped"]),
        controller=_controller(str(a["controller"])) if "controller" in a else None,
        projection=json.loads(str(a["projection"])) if "projection" in a else None,
    )
    return command, str(a["sha256"])


def _controller(text: str) -> JointController:
    """A command's controller from its JSON (``frequency``, ``hold``, ``delay``)."""
    entry = json.loads(text)
    return JointController(entry["frequency"], entry["hold"], entry["delay"])


def _read_csv(file: Path) -> tuple[Command, str]:
    meta: dict[str, str] = {}
    rows = []
    header: list[str] | None = None
    for line in file.read_text(encoding="utf-8").splitlines():
        if line.startswith("#"):
            key, eq, value = line[1:].partition("=")
            if eq:
                meta[key.strip()] = value.split("  [")[0].strip()
        elif line.strip():
            if header is None:
                header = [c.strip() for c in line.split(",")]
            else:
                rows.append([float(c) for c in line.split(",")])
    if f"# {COMMAND_FORMAT}" not in file.read_text(encoding="utf-8") or header is None:
        raise ConfigError(
            f"{file} is not a pd-ilc command (no '# {COMMAND_FORMAT}' line or no header)",
            name="command",
            value=str(file),
        )
    names = tuple(json.loads(meta["joints"]))
    nv = len(names)
    table = np.array(rows, dtype=np.float64)

    def array(key: str) -> Any:
        value = json.loads(meta[key])
        return None if value is None else np.array(value, dtype=np.float64)

    command = Command(
        trial=int(meta["trial"]),
        t=table[:, 0],
        qd=table[:, 1 : 1 + nv],
        dqd=table[:, 1 + nv : 1 + 2 * nv],
        feedforward=table[:, 1 + 2 * nv :],
        kp=array("kp"),
        kd=array("kd"),
        q0=array("q0"),
        dq0=array("dq0"),
        joint_names=names,
        beta=float(meta["beta"]),
        torque_limit=array("torque_limit"),
        max_torque_rate=array("max_torque_rate"),
        clipped=str(json.loads(meta["clipped"])),
        controller=_controller(meta["controller"]) if "controller" in meta else None,
        projection=json.loads(meta["projection"]) if "projection" in meta else None,
    )
    return command, meta["command"]


__all__ = [
    "COMMAND_FORMAT",
    "FEEDFORWARD_BEFORE",
    "RATE_TIME",
    "Command",
    "check_feedforward",
    "command_csv",
    "command_npz",
    "command_sha256",
    "default_torque_rate",
    "feedforward_hold",
    "projection_report",
    "read_command",
]
