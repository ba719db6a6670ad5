"""The benchmark reports (``benchmarks/*.json``) as Markdown tables.

``python benchmarks/report.py`` prints every table; the documentation's benchmark page
calls :func:`section` for each report at build time, so that its tables are the JSON's
numbers and never copied by hand. A report that lacks its ``command``, ``machine`` or
``date`` (written before the benchmarks recorded them) says "not recorded" there.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent


@dataclass(frozen=True)
class Table:
    """One table: a caption, the column names and the rows (already formatted)."""

    caption: str
    header: Sequence[str]
    rows: Sequence[Sequence[str]]
    align: str = ""  # per column "l" or "r"; default: first left, the rest right

    def markdown(self) -> str:
        """The table in (GitHub-flavoured) Markdown, its caption in bold above it."""
        align = self.align or "l" + "r" * (len(self.header) - 1)
        rule = ["---:" if a == "r" else "---" for a in align]
        lines = [f"**{self.caption}**", ""] if self.caption else []
        lines.append("| " + " | ".join(self.header) + " |")
        lines.append("| " + " | ".join(rule) + " |")
        lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in self.rows]
        return "\n".join(lines)


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|")


def num(x: float | None, digits: int = 2) -> str:
    """A number in ``digits`` significant figures (``inf``, ``-`` for none)."""
    if x is None:
        return "-"
    x = float(x)
    if math.isinf(x):
        return "inf"
    if math.isnan(x):
        return "nan"
    if x == 0:
        return "0"
    if 1e-3 <= abs(x) < 1e5:
        decimals = max(digits - 1 - math.floor(math.log10(abs(x))), 0)
        return f"{x:.{decimals}f}"
    return f"{x:.{digits - 1}e}"


def ms(seconds: float | None) -> str:
    """Seconds as milliseconds, one decimal."""
    return "-" if seconds is None else f"{1e3 * float(seconds):.1f}"


def load(name: str, folder: Path = HERE) -> dict[str, Any]:
    """The report ``folder/name`` as a dict."""
    return json.loads((folder / name).read_text(encoding="utf-8"))


def provenance(report: dict[str, Any]) -> str:
    """What was run, where and when, in one Markdown paragraph."""

    def field(key: str) -> str:
        value = report.get(key)
        if key == "machine" and not value:
            value = report.get("platform")  # the older reports' name for it
        return "not recorded" if value in (None, "") else str(value)

    command = report.get("command")
    cmd = f"`{command}`" if command else "not recorded"
    return f"Command: {cmd}. Machine: {field('machine')}. Date: {field('date')}."


# -- one function per report: its tables -------------------------------------------------


def trial_tables(report: dict[str, Any]) -> list[Table]:
    """``bench_trial.py``: one 5 s trial per integrator setting, against the RK4 loop."""
    labels = {
        "paper": "paper arm, gains 210",
        "paper-2100": "paper arm, gains 2100",
        "ur5": "UR5",
    }
    tables = []
    for key, robot in report["robots"].items():
        rows = [
            [
                f"plain Python RK4 over pin.aba, dt {robot['rk4_dt']:g} s",
                ms(robot["rk4_seconds"]),
                num(robot["rk4_error"]),
                "-",
                "1",
            ]
        ]
        for entry in robot["pd_ilc"]:
            rows.append(
                [
                    entry["setting"],
                    ms(entry["seconds"]),
                    num(entry["error"]),
                    str(entry.get("steps", "-")),
                    num(entry["rk4_over_this"], 3),
                ]
            )
        tables.append(
            Table(
                f"{labels.get(key, key)} ({robot['nv']} joints)",
                ["setting", "time [ms]", "max state error", "steps", "RK4 time / this"],
                rows,
            )
        )
    return tables


def noise_tables(report: dict[str, Any]) -> list[Table]:
    """``bench_noise.py``: trials with measurement noise (a kink at every grid point)."""
    rows = [
        [robot, e["setting"], ms(e["seconds"]), str(e["steps"]), num(e["q_error"])]
        for robot, entries in report["robots"].items()
        for e in entries
    ]
    return [
        Table(
            "",
            ["robot", "setting", "time [ms]", "steps", "max q error [rad]"],
            rows,
            align="llrrr",
        )
    ]


def suite_tables(report: dict[str, Any]) -> list[Table]:
    """``run_benchmarks.py``: backends, batches and growth on four robots."""
    batch = report.get("batch", "B")
    rows = []
    for name, r in report["robots"].items():
        rows.append(
            [
                name,
                str(r["nv"]),
                ms(r["single_s"]),
                ms(r["single_python_s"]),
                ms(r["single_long_steps_s"]),
                ms(r["batched_python_per_trial_s"]),
                ms(r["batched_native_per_trial_s"]),
                ms(r["rk4_1ms_s"]),
                num(r["rk4_1ms_error"]),
                num(r["long_steps_error"]),
            ]
        )
    main = Table(
        f"time per trial [ms] ({report['duration_s']:g} s trials; batches of {batch})",
        [
            "robot",
            "nv",
            "C++",
            "NumPy",
            "long steps",
            "NumPy batch",
            "C++ batch",
            "RK4 1 ms",
            "RK4 error",
            "long-step error",
        ],
        rows,
    )
    eq_rows = []
    for gain, e in report.get("equal_accuracy_paper", {}).items():
        eq_rows.append(
            [
                f"{float(gain):g}",
                f"{ms(e['rk4_s'])} (dt {e['rk4_dt']:g} s)",
                num(e["rk4_error"]),
                f"{ms(e['rodas3_s'])} ({e['rodas3_steps']} steps)",
                num(e["rodas3_error"]),
                num(e["rk4_over_rodas3"], 3),
            ]
        )
    equal = Table(
        "paper arm at equal accuracy: RK4 at the largest stable step against RODAS3",
        ["gain", "RK4 [ms]", "RK4 error", "RODAS3 [ms]", "RODAS3 error", "RK4 / RODAS3"],
        eq_rows,
    )
    growth = report.get("growth", {})
    grow_rows = []
    for what, unit in (("batch", "trials"), ("duration", "s"), ("joints", "joints")):
        for size, seconds in growth.get(what, {}).items():
            grow_rows.append([what, f"{float(size):g} {unit}", ms(seconds)])
    grows = Table("growth: time per trial", ["varied", "size", "time [ms]"], grow_rows, "llr")
    return [t for t in (main, equal, grows) if t.rows]


def chain_tables(report: dict[str, Any]) -> list[Table]:
    """``bench_chains.py``: chains of N joints, the default against RK4 and BDF."""
    first, second, third = [], [], []
    for name, c in report["chains"].items():
        d = c["default"]
        rk4 = c.get("rk4_equal_accuracy") or {}
        grid = c.get("rodas3_grid") or {}
        first.append(
            [
                name.removeprefix("chain"),
                num(c["stiffness_per_s"]),
                ms(d["seconds"]),
                str(d["n_steps_taken"]),
                num(1e6 * d["seconds_per_step"], 3),
                num(d["q_error"]),
                f"{ms(grid.get('seconds'))} ({grid.get('steps', '-')})",
                num(rk4.get("dt")),
                ms(rk4.get("seconds")),
                num(rk4.get("default_over_rk4")),
                num(c["tracking_error_rad"]),
                num(c["max_real_eigenvalue_per_s"]),
            ]
        )
        u = c.get("under_default_gains")
        if u:
            ff = u.get("learned_feedforward") or {}
            second.append(
                [
                    name.removeprefix("chain"),
                    f"{num(u['kd_min'], 3)} to {num(u['kd_max'], 4)}",
                    num(u["stiffness_per_s"]),
                    num(u["max_real_eigenvalue_per_s"]),
                    num(u["tracking_error_rad"]),
                    ms(u["seconds"]),
                    str(u["n_steps_taken"]),
                    num(u["q_error"]),
                    ms(ff.get("seconds")),
                    str(ff.get("n_steps_taken", "-")),
                    num(ff.get("q_error")),
                ]
            )
        for gains, source in (("benchmark", c), ("default", u or {})):
            for method, key in (("SciPy BDF", "scipy_bdf"), ("Bdf (C++)", "kernel_bdf")):
                for entry in source.get(key, []):
                    third.append(
                        [
                            name.removeprefix("chain"),
                            gains,
                            f"{method}, rtol {entry['rtol']:g}",
                            ms(entry["seconds"]),
                            str(entry["n_steps_taken"]),
                            num(entry["q_error"]),
                        ]
                    )
    return [
        Table(
            "the benchmark's gains (Kp = Kd = 100 diag M(0), at least 5)",
            [
                "joints",
                "max abs eigenvalue [1/s]",
                "default [ms]",
                "steps",
                "per step [us]",
                "default error",
                "RODAS3 grid [ms] (steps)",
                "RK4 stable dt [s]",
                "RK4 [ms]",
                "default / RK4",
                "max abs(qd - q) [rad]",
                "largest Re eigenvalue [1/s]",
            ],
            first,
        ),
        Table(
            "pd-ilc's default gains: the first trial, and a trial replaying a feedforward",
            [
                "joints",
                "Kd [N m s/rad]",
                "max abs eigenvalue [1/s]",
                "largest Re eigenvalue [1/s]",
                "max abs(qd - q) [rad]",
                "default [ms]",
                "steps",
                "error",
                "with feedforward [ms]",
                "steps",
                "error",
            ],
            second,
        ),
        Table(
            "multistep methods on the first trials",
            ["joints", "gains", "method", "time [ms]", "steps", "max q error [rad]"],
            third,
            align="lllrrr",
        ),
    ]


def model_based_tables(report: dict[str, Any]) -> list[Table]:
    """``bench_model_based.py``: trials to a target error, and the cost of an update."""
    target = report.get("target_rad", 1e-5)
    tables = []
    for robot, laws in report["trials"].items():
        n = max(len(v["max_abs_error"]) for v in laws.values())
        shown = [j for j in range(min(n, 4))]
        rows = []
        for law, v in laws.items():
            errors = v["max_abs_error"]
            at = v.get("first_trial_at_target")
            rows.append(
                [law]
                + [num(errors[j]) if j < len(errors) else "-" for j in shown]
                + [str(at) if at is not None else f"not in {len(errors)}"]
            )
        tables.append(
            Table(
                f"{robot}: max abs(e) [rad] per trial",
                ["law"] + [f"trial {j}" for j in shown] + [f"first trial <= {target:g}"],
                rows,
            )
        )
    costs = report.get("ur5_costs")
    if costs:
        sim = costs["simulate_s"]
        rows = [
            ["simulated trial", ms(sim), "1"],
            [
                f"norm-optimal update ({costs.get('lift_threads', 1)} threads)",
                ms(costs["norm_optimal_update_s"]),
                num(costs["norm_optimal_update_s"] / sim),
            ],
            [
                "norm-optimal update (1 thread)",
                ms(costs["norm_optimal_update_1_thread_s"]),
                num(costs["norm_optimal_update_1_thread_s"] / sim),
            ],
            [
                "certificate of one trial pair",
                ms(costs["certificate_pair_s"]),
                num(costs["certificate_pair_s"] / sim),
            ],
        ]
        tables.append(Table("UR5, 5 s trials: cost", ["step", "time [ms]", "trials' worth"], rows))
    growth = report.get("growth", {})
    rows = []
    for what in ("duration", "joints"):
        for size, g in growth.get(what, {}).items():
            label = (
                f"{float(size):g} s" if what == "duration" else f"{size} ({g.get('nv')} joints)"
            )
            rows.append(
                [
                    what,
                    label,
                    ms(g["simulate_s"]),
                    ms(g["norm_optimal_update_s"]),
                    ms(g["certificate_pair_s"]),
                ]
            )
    if rows:
        tables.append(
            Table(
                "growth with the horizon (UR5) and with the joints (1 s)",
                ["varied", "size", "trial [ms]", "update [ms]", "certificate pair [ms]"],
                rows,
                align="llrrr",
            )
        )
    return tables


def second_engine_tables(report: dict[str, Any]) -> list[Table]:
    """``bench_second_engine.py``: the same experiments on pd-ilc and on MuJoCo."""
    rows = []
    for r in report["rows"]:
        a, b = r["max_abs_error_pd_ilc"], r["max_abs_error_mujoco"]
        shown = [j for j in (0, 1, 2, 5) if j < len(a)]
        label = f"{r['experiment']} ({r['case']})"
        rows.append(
            [
                f"{label}, pd-ilc",
                *(num(a[j], 4) for j in shown),
                "",
                ms(r["seconds_per_trial_pd_ilc"]),
            ]
        )
        rows.append(
            [
                f"{label}, MuJoCo",
                *(num(b[j], 4) for j in shown),
                num(max(r["relative_difference"]), 2),
                ms(r["seconds_per_trial_mujoco"]),
            ]
        )
    substeps = report.get("mujoco_substeps")
    tables = [
        Table(
            f"max abs(e) [rad] per trial; MuJoCo's RK4 with {substeps} substeps per grid step",
            [
                "experiment (law), engine",
                "trial 0",
                "trial 1",
                "trial 2",
                "trial 5",
                "largest relative difference",
                "time per trial [ms]",
            ],
            rows,
        )
    ]
    held = report.get("sampled_rows", [])
    if held:
        a = held[0]["max_abs_error_pd_ilc"]
        shown = list(range(len(a)))
        sampled = [
            [
                "pd-ilc",
                *(num(a[j], 4) for j in shown),
                "",
                ms(held[0]["seconds_per_trial_pd_ilc"]),
                "",
            ]
        ]
        for r in held:
            b = r["max_abs_error_mujoco"]
            sampled.append(
                [
                    f"MuJoCo, {r['mujoco_substeps']} substep(s), data.ctrl",
                    *(num(b[j], 4) for j in shown),
                    num(max(r["relative_difference"]), 2),
                    ms(r["seconds_per_trial_mujoco"]),
                    f"{r['ratio']:.2f}",
                ]
            )
        c = held[0]["controller"]
        tables.append(
            Table(
                f"UR5 example under a {c['frequency']:g} Hz {c['hold']} PD (delay {c['delay']}): "
                "max abs(e) [rad] per trial",
                [
                    "engine",
                    *(f"trial {j}" for j in shown),
                    "largest relative difference",
                    "time per trial [ms]",
                    "MuJoCo / pd-ilc",
                ],
                sampled,
            )
        )
    return tables


def command_tables(report: dict[str, Any]) -> list[Table]:
    """``bench_commands.py``: the first commands, as new processes."""
    rows = [[f"`{cmd}`", f"{s:.2f}"] for cmd, s in report["seconds"].items()]
    return [Table(f"median of {report.get('repeats', '?')}", ["command", "wall time [s]"], rows)]


def install_tables(report: dict[str, Any]) -> list[Table]:
    """``bench_install.py``: a fresh ``pip install .`` (the C++ kernel compiled)."""
    rows = [
        ["wall time", f"{report['wall_seconds']:g} s"],
        ["compiler's peak memory", f"{report['peak_memory_mb']:g} MB"],
        ["C++ kernel built", "yes" if report.get("native_kernel") else "no"],
    ]
    return [Table("", ["measure", "value"], rows, align="lr")]


def sampled_tables(report: dict[str, Any]) -> list[Table]:
    """``bench_sampled.py``: a sampled (zero-order-hold) trial against a plain RK4 loop."""
    c = report["controller"]
    rows = [
        [
            f"plain RK4 loop, tick/{report['rk4_loop']['substeps_per_tick']}",
            ms(report["rk4_loop"]["seconds"]),
            num(report["rk4_loop"]["max_q_error_rad"]),
        ],
        ["NumPy reference (DOP853)", ms(report["numpy_reference"]["seconds"]), "-"],
    ]
    for entry in report["kernel_ladder"]:
        rows.append(
            [
                f"C++ kernel, rtol {entry['rtol']:g} ({entry['steps']} steps)",
                ms(entry["seconds"]),
                num(entry["max_q_error_rad"]),
            ]
        )
    rows.append(["continuous PD, the default", ms(report["continuous_default"]["seconds"]), "-"])
    caption = (
        f"{report['robot']}, {report['duration_s']:g} s at {c['frequency']:g} Hz, hold "
        f"{c['hold']}, delay {c['delay']}: RK4 time / C++ time "
        f"{report['speedup_over_rk4_loop']:.1f}, C++ time / continuous default "
        f"{report['ratio_to_continuous_default']:.1f}"
    )
    return [Table(caption, ["trial", "time [ms]", "max q error [rad]"], rows)]


def robust_tables(report: dict[str, Any]) -> list[Table]:
    """``bench_robust.py``: the robust certificate over a payload range, in trials."""
    trial = report["trial_s"]
    low, high = report["payload_range_kg"]
    rows = []
    for law, r in report["payload_range"].items():
        rows.append(
            [
                law,
                f"{r['points']} x {r['pairs']}",
                num(r["seconds"], 3),
                num(r["trials_worth"], 3),
                f"{r['norm']:.4f} at {r['worst'][0]:g} kg",
                f"{r['spectral_radius']:.4f}",
                r["verdict"],
            ]
        )
    caption = (
        f"{report['robot']}, {report['duration_s']:g} s trials, payload {low:g} .. {high:g} kg "
        f"at tool0 (grid 5, 2 refinements): one simulated trial {ms(trial)} ms; NumPy's BLAS "
        f"threads: {report.get('openblas_num_threads', 'not recorded')}"
    )
    tables = [
        Table(
            caption,
            [
                "law",
                "points x pairs",
                "time [s]",
                "trials' worth",
                "worst norm",
                "radius",
                "verdict",
            ],
            rows,
        )
    ]
    bounds = [
        [
            law,
            f"{r['norm']:.4f}",
            f"{r['bound_norm']:.4f}",
            num(r["curvature"][0], 3),
            num(r["seconds"], 3),
            num(r["trials_worth"], 3),
        ]
        for law, r in report.get("bound_between_grid_points", {}).items()
    ]
    if bounds:
        tables.append(
            Table(
                "the bound between grid points (curvature=True, the same range): the grid's "
                "largest norm, the bound (an estimate from the curvature along the payload), "
                "and the certificate's cost with it",
                [
                    "law",
                    "grid max",
                    "bound",
                    "curvature [1/kg^2]",
                    "time [s]",
                    "trials' worth",
                ],
                bounds,
            )
        )
    growth = []
    labels = (
        ("grid", "grid of {} (1 parameter)"),
        ("parameters", "{} parameter(s)"),
        ("axes", "{} parameter(s), axis search"),
    )
    for key, label in labels:
        for n, r in report["growth"].get(key, {}).items():
            growth.append(
                [
                    label.format(n),
                    str(r["points"]),
                    num(r["seconds"], 3),
                    num(r["trials_worth"], 3),
                    num(r["trials_worth"] / r["points"], 2),
                ]
            )
    tables.append(
        Table(
            "growth, the fixed law, no refinement (parameters: grid of 3 each, or the axis "
            "search)",
            ["box", "points", "time [s]", "trials' worth", "per point"],
            growth,
        )
    )
    return tables


def sampled_lift_tables(report: dict[str, Any]) -> list[Table]:
    """``bench_sampled_lift.py``: a norm-optimal update on the sampled loop's lifted model."""
    c = report["controller"]
    held, cont = report["sampled"], report["continuous"]
    rows = [
        [
            f"{c['frequency']:g} Hz zoh, delay {c['delay']} (state {held['n_state']})",
            ms(held["trial_seconds"]),
            ms(held["lift_seconds"]),
            ms(held["riccati_seconds"]),
            ms(held["update_seconds"]),
            f"{held['update_over_trial']:.2f}",
        ],
        [
            f"continuous PD (state {cont['n_state']})",
            ms(cont["trial_seconds"]),
            "-",
            "-",
            ms(cont["update_seconds"]),
            f"{cont['update_over_trial']:.2f}",
        ],
    ]
    caption = f"{report['robot']}, {report['duration_s']:g} s: one norm-optimal update"
    head = ["loop", "trial [ms]", "lift [ms]", "Riccati [ms]", "update [ms]", "update / trial"]
    return [Table(caption, head, rows)]


def identification_tables(report: dict[str, Any]) -> list[Table]:
    """``bench_identification.py``: identification from one trial against simulating one."""
    rows = [
        ["one simulated trial (simulate_trial, default)", ms(report["simulate_s"])],
        ["identification of the tool and friction (22 parameters)", ms(report["identify_s"])],
    ]
    caption = (
        f"UR5, {report['duration_s']:g} s at 1 kHz: identification / simulation "
        f"{report['identify_over_simulate']:.2f} (target <= {report['target']:g}); the mass "
        f"within {report['mass_error']:.2%}, the friction within {report['friction_error']:.2%}"
    )
    return [Table(caption, ["step", "time [ms]"], rows)]


#: bench_constrained.py's target: a constrained update within 10 simulated trials' time.
CONSTRAINED_TARGET = 10.0


def _constrained_row(first: str, r: dict[str, Any]) -> list[str]:
    if "infeasible" in r:  # the limits left no feasible update
        return [first, "infeasible", *["-"] * 7]
    status = r["status"] or {}
    return [
        first,
        ms(r["trial_seconds"]),
        ms(r["riccati_update_seconds"]),
        num(r["constrained_update_seconds"], 3),
        f"{num(r['warm_update_seconds'], 2)} ({r['warm_solver']})",
        f"{r['update_over_trial']:.0f} / {r['warm_update_seconds'] / r['trial_seconds']:.0f}",
        str(status.get("iterations", "-")),
        str(sum(status.get("active_constraints", []))),
        f"{num(r['error_q_trial0'], 3)} -> {num(r['error_q_trial1'], 3)}",
    ]


def constrained_tables(report: dict[str, Any]) -> list[Table]:
    """``bench_constrained.py``: one constrained norm-optimal update against one trial."""
    head = [
        "trial [ms]",
        "Riccati [ms]",
        "cold [s]",
        "warm [s]",
        "update / trial (cold / warm)",
        "iterations",
        "active",
        "Q-norm of e, trial 0 -> 1",
    ]
    runs = [r for r in report["horizons"] + report.get("rates_at_2s", []) if "infeasible" not in r]
    ratios = [r["update_over_trial"] for r in runs]
    warm = [r["warm_update_seconds"] / r["trial_seconds"] for r in runs]
    met = sum(x <= CONSTRAINED_TARGET for x in ratios)
    verdict = (
        f"the target update / trial <= {CONSTRAINED_TARGET:g} met in {met} of {len(ratios)} "
        f"runs (cold {min(ratios, default=math.nan):.0f} to "
        f"{max(ratios, default=math.nan):.0f}, warm {min(warm, default=math.nan):.0f} to "
        f"{max(warm, default=math.nan):.0f})"
    )
    caption = (
        f"UR5 example, rate bound {report['rate_bound']:g} N m/s: one constrained update "
        f"(cold, then warm from its active set) against one simulated trial; {verdict}"
    )
    horizons = [
        _constrained_row(f"{r['duration_s']:g} s ({r.get('n_steps', '-')} steps)", r)
        for r in report["horizons"]
    ]
    tables = [Table(caption, ["horizon", *head], horizons)]
    rates = report.get("rates_at_2s") or []
    if rates:
        rows = [_constrained_row(f"{r['rate_bound']:g}", r) for r in rates]
        tables.append(
            Table("2 s, the rate bound loose and tight", ["rate bound [N m/s]", *head], rows)
        )
    return tables


def soak_tables(report: dict[str, Any]) -> list[Table]:
    """``soak.py``: long runs and their memory, kills resumed bit for bit."""
    parts = report["parts"]
    rows = []
    for key, label in (("paper", "paper case, RSS"), ("paper_tracemalloc", "paper case, traced")):
        part = parts.get(key)
        if part:
            growth = part["growth"]
            rows.append(
                [
                    f"{label}, {part['trials']} trials",
                    f"{growth['growth_bytes_per_trial'] / 1e3:.1f}",
                    f"{growth['record_bytes_per_trial'] / 1e3:.1f}",
                    f"{growth['excess_bytes_per_trial'] / 1e3:+.1f}",
                ]
            )
    ur5 = parts.get("ur5")
    if ur5:
        for key, label in (("rss", "RSS"), ("tracemalloc", "traced")):
            growth = ur5.get(key)
            if growth:
                rows.append(
                    [
                        f"UR5, {label}, {growth.get('trials', ur5['trials'])} trials",
                        f"{growth['growth_bytes_per_trial'] / 1e3:.1f}",
                        f"{growth['record_bytes_per_trial'] / 1e3:.1f}",
                        f"{growth['excess_bytes_per_trial'] / 1e3:+.1f}",
                    ]
                )
    tables = [
        Table(
            "memory per trial [kB]: growth, the trial record the history keeps, the excess",
            ["run", "growth", "record", "excess"],
            rows,
        )
    ]
    other = []
    kills = parts.get("kills")
    if kills:
        other.append(
            [
                f"{kills['kills']} kills at random moments, each resumed",
                f"{kills['resumed_equal_bit_for_bit']} equal to the uninterrupted run bit for bit",
            ]
        )
    sweep = parts.get("sweep")
    if sweep:
        other.append(
            [
                f"a {sweep['points']:,}-point sweep ({sweep['wall_time_s']:.0f} s, "
                f"{sweep['failed_points']} failed)",
                f"RSS {sweep['rss_growth_bytes_per_point'] / 1e3:+.1f} kB per point (a point "
                f"file is {sweep['point_file_bytes'] / 1e3:.1f} kB)",
            ]
        )
    if other:
        tables.append(Table("", ["run", "result"], other, align="ll"))
    return tables


@dataclass(frozen=True)
class Report:
    """One benchmark: its JSON file, the script that writes it and its tables."""

    file: str
    script: str
    tables: Callable[[dict[str, Any]], list[Table]]


REPORTS = {
    "trial": Report("trial_results.json", "bench_trial.py", trial_tables),
    "noise": Report("noise_results.json", "bench_noise.py", noise_tables),
    "suite": Report("results.json", "run_benchmarks.py", suite_tables),
    "chains": Report("chains_results.json", "bench_chains.py", chain_tables),
    "model_based": Report("model_based_results.json", "bench_model_based.py", model_based_tables),
    "second_engine": Report(
        "second_engine_results.json", "bench_second_engine.py", second_engine_tables
    ),
    "commands": Report("commands_results.json", "bench_commands.py", command_tables),
    "install": Report("install_results.json", "bench_install.py", install_tables),
    "sampled": Report("sampled_results.json", "bench_sampled.py", sampled_tables),
    "robust": Report("robust_results.json", "bench_robust.py", robust_tables),
    "sampled_lift": Report(
        "sampled_lift_results.json", "bench_sampled_lift.py", sampled_lift_tables
    ),
    "identification": Report(
        "identification_results.json", "bench_identification.py", identification_tables
    ),
    "constrained": Report("constrained_results.json", "bench_constrained.py", constrained_tables),
    "soak": Report("soak_results.json", "soak.py", soak_tables),
}


def section(key: str, folder: Path = HERE) -> str:
    """A report's tables and provenance, as Markdown."""
    report = REPORTS[key]
    data = load(report.file, folder)
    parts = [provenance(data) + f" File: `benchmarks/{report.file}`."]
    parts += [table.markdown() for table in report.tables(data)]
    return "\n\n".join(parts)


def main() -> int:
    """Print every report's tables."""
    for key, report in REPORTS.items():
        print(f"## {report.script}\n\n{section(key)}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
