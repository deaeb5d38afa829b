"""Plots of one run (PNG): the robot in the pipe at a few instants, position and speed,
normal and friction forces per contact with mu N, drive torques with the saturation line,
hinge angles and SEA torques."""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cosim.pipe import draw_pipe  # noqa: E402


def _robot(ax, pose: dict, color: str | tuple[float, ...], alpha: float) -> None:
    r = pose["radius"]
    for name, a, b in zip(pose["names"], pose["start"], pose["end"]):
        lw = 1.5 if name.startswith("L") else 0.0
        if lw:
            ax.plot([a[0], b[0]], [a[1], b[1]], color=color, lw=2, alpha=alpha, zorder=3)
        else:
            d = b - a
            n = np.array([-d[1], d[0]]) / max(np.hypot(*d), 1e-12) * r
            poly = np.array([a + n, b + n, b - n, a - n])
            ax.fill(poly[:, 0], poly[:, 1], color=color, alpha=alpha * 0.5, zorder=2, lw=0)
    c = pose["contacts"]
    ax.plot(c[:, 0], c[:, 1], ".", color=color, ms=3, alpha=alpha, zorder=4)


def plot_run(asm, data: dict[str, np.ndarray], snapshots: list[tuple[float, dict]], out: Path,
             invalid: dict | None = None) -> list[Path]:
    """The run's plots into out; `invalid` (an InvariantViolation's as_dict) marks every title."""
    name = asm.scenario.name + ("" if invalid is None else
                                f" (INVALID: {invalid['invariant']}, {invalid['body']} at {invalid['time_s']:.3g} s)")
    picks = snapshots[:: max(1, len(snapshots) // 6)]
    if picks[-1][0] != snapshots[-1][0]:
        picks.append(snapshots[-1])
    return [_robot_in_pipe(asm, picks, name, out), _snapshots(asm, picks, name, out),
            _position_speed(asm, data, name, out), _contact_forces(asm, data, name, out),
            _actuators(asm, data, name, out)]


def _robot_in_pipe(asm, picks: list[tuple[float, dict]], name: str, out: Path) -> Path:
    fig, ax = plt.subplots(figsize=(7, 7))
    draw_pipe(ax, asm.net)
    cmap = plt.get_cmap("viridis")
    labelled: list[np.ndarray] = []
    for k, (ts, pose) in enumerate(picks):
        colour = cmap(k / max(1, len(picks) - 1))
        _robot(ax, pose, colour, 0.9)
        at = np.asarray(pose["start"][0], dtype=float)
        if all(np.hypot(*(at - p)) > 0.04 for p in labelled):      # a stalled robot's instants would overlap
            ax.annotate(f"{ts:.2f} s", (float(at[0]), float(at[1])), fontsize=7, color=colour)
            labelled.append(at)
    times = [ts for ts, _ in picks]
    bar = fig.colorbar(plt.cm.ScalarMappable(norm=plt.Normalize(times[0], times[-1]), cmap=cmap), ax=ax,
                       shrink=0.6, pad=0.02)
    bar.set_label("time [s]")
    ax.set_title(f"{name}: robot at {len(picks)} instants")
    if asm.mirrored:  # simulated mirrored (M1/M3 on the right wall): show the pipe as specified
        ax.invert_xaxis()
        ax.set_xlabel("x [m] of the mirrored simulation, shown flipped (M1, M3 on the right wall)")
    if not asm.mirrored:
        ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    ax.xaxis.set_major_locator(plt.MaxNLocator(4))
    return _save(fig, out / "robot_in_pipe.png")


def _snapshots(asm, picks: list[tuple[float, dict]], name: str, out: Path) -> Path:
    """The instants side by side, each zoomed on the robot."""
    n = min(6, len(picks))
    sel = [picks[k] for k in sorted({round(k * (len(picks) - 1) / max(1, n - 1)) for k in range(n)})]
    n = len(sel)
    fig, axes = plt.subplots(1, n, figsize=(2.6 * n, 4.2), squeeze=False)
    for ax, (ts, pose) in zip(axes[0], sel):
        draw_pipe(ax, asm.net, centreline=False, joints=False)
        _robot(ax, pose, "tab:blue", 0.9)
        pts = np.vstack([pose["start"], pose["end"]])
        lo, hi = pts.min(axis=0) - 0.06, pts.max(axis=0) + 0.06
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        if asm.mirrored:
            ax.invert_xaxis()
        ax.set_title(f"t = {ts:.2f} s", fontsize=9)
        ax.tick_params(labelsize=7)
        ax.xaxis.set_major_locator(plt.MaxNLocator(2))
        ax.set_xlabel("x [m]", fontsize=8)
    axes[0][0].set_ylabel("y [m]")
    fig.suptitle(f"{name}: the robot at {n} instants (zoomed)")
    return _save(fig, out / "robot_snapshots.png")


def _position_speed(asm, data: dict[str, np.ndarray], name: str, out: Path) -> Path:
    t = data["time_s"]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    a1.plot(t, data["robot.ref.s"] - data["robot.ref.s"][0], label="distance along the pipe")
    a1.set_ylabel("distance [m]")
    a2.plot(t, data["robot.ref.v"], label="robot speed")
    a2.plot(t, data[f"{asm.drive_names[0]}.w_ref"] * asm.params.sprocket_radius, "--", label="commanded track speed")
    a2.plot(t, data[f"{asm.drive_names[0]}.v_track"], ":", label="track speed (M1 left)")
    a2.set_ylabel("speed [m/s]")
    a2.set_xlabel("time [s]")
    for a in (a1, a2):
        a.grid(alpha=0.3)
        _legend_right(a)
    fig.suptitle(f"{name}: position and speed")
    return _save(fig, out / "position_speed.png")


def _contact_forces(asm, data: dict[str, np.ndarray], name: str, out: Path) -> Path:
    """Normal and traction force per contact, with the friction limit mu N."""
    t = data["time_s"]
    contacts = sorted({c[len("robot."):-len(".own.N")] for c in data if c.endswith(".own.N")})
    n = len(contacts)
    cols = 3
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(11, 2.4 * rows), sharex=True, squeeze=False)
    for ax, c in zip(axes.flat, contacts):
        N = data[f"robot.{c}.own.N"] + data[f"robot.{c}.opp.N"]
        F = data[f"robot.{c}.own.F"] + data[f"robot.{c}.opp.F"]
        mu = np.asarray(asm.net.mu(np.clip(data["robot.ref.s"], 0, asm.net.total_length)))
        ax.plot(t, N, label="N")
        ax.plot(t, F, label="F (traction)")
        ax.plot(t, mu * N, "k--", lw=0.8, label="mu N")
        sl = (data[f"robot.{c}.own.slide"] > 0) & (data[f"robot.{c}.own.N"] > 0.05)
        if np.any(sl):
            ax.plot(t[sl], F[sl], "r.", ms=2, label="sliding")
        ax.set_title(c, fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes.flat[n:]:
        ax.axis("off")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=8, ncol=4, loc="upper center", bbox_to_anchor=(0.5, 0.0))
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    for ax in axes[:, 0]:
        ax.set_ylabel("force [N]")
    fig.suptitle(f"{name}: normal and friction force per contact")
    return _save(fig, out / "contact_forces.png")


def _actuators(asm, data: dict[str, np.ndarray], name: str, out: Path) -> Path:
    """Drive torques against their saturation; hinge angles against the checks' limit
    and the SEA torques (foldable modules), or the passive joint torques (rigid ones)."""
    t = data["time_s"]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for d in asm.drive_names:
        a1.plot(t, data[f"{d}.tau_out"], lw=0.9, label=d.replace("drive_", ""))
    tau_max = asm.scenario.actuators.get("DriveMotor", {}).get("tau_max", 1.0)
    for sgn in (1, -1):
        a1.axhline(sgn * tau_max, color="r", ls="--", lw=1)
    a1.set_ylabel("drive torque [N m]")
    a1.set_title("crawler drives (red: saturation)")
    _legend_right(a1)
    if asm.sea_names:
        for s in asm.sea_names:
            m, h = s[4:6], s[6:]
            a2.plot(t, np.degrees(data[f"robot.{m}.{h}.q"]), lw=0.9, label=f"{m}.{h} angle")
        limit = asm.scenario.checks.hinge_limit_deg
        for sgn in (1, -1):
            a2.axhline(sgn * limit, color="r", ls="--", lw=1)
        a2.set_ylabel("hinge angle [deg]")
        a2.set_title(f"fold hinges (red: the limit, [checks] hinge_limit_deg = {limit:g})")
        ax3 = a2.twinx()
        for s in asm.sea_names:
            ax3.plot(t, data[f"{s}.tau_hinge"], ":", lw=0.8)
        ax3.set_ylabel("SEA torque [N m] (dotted, the angle's colour)")
        _legend_right(a2, offset=1.12)
    else:
        for k in (1, 2, 3, 4):
            a2.plot(t, data[f"robot.J{k}.tau"], label=f"J{k}")
        a2.set_ylabel("spring torque [N m]")
        _legend_right(a2)
        a2.set_title("rigid modules: passive joint torques")
    a2.set_xlabel("time [s]")
    for a in (a1, a2):
        a.grid(alpha=0.3)
    fig.suptitle(f"{name}: actuators")
    return _save(fig, out / "actuators.png")


def _legend_right(ax, offset: float = 1.01) -> None:
    """The legend beside the axes, where it hides no curve (the figure grows to hold it)."""
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(offset, 1.0), borderaxespad=0.0)


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")    # legends outside the axes are kept whole
    plt.close(fig)
    return path
