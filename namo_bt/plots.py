"""The mission picture ``trajectory.png``: what happened and why.

Static map (grey), explored cells (pale blue), the MOs' true footprints (for evaluation, dashed
squares) and the executive's 95% belief ellipses with their dilation, the path driven (coloured
by robot time), start and goal, and each decision marked where it was taken with its options'
intervals and the choice.
"""

from __future__ import annotations

import math

import numpy as np


def plot_trajectory(path, knowledge, mission, trajectory, truth, report) -> None:
    """Write the mission picture to ``path``: the map and explored area, the true MOs, the
    belief regions, the path driven coloured by robot time, each decision with its intervals
    and each contact with what was touched."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    fig, ax = plt.subplots(figsize=(11, 8.5))
    _draw_map(ax, knowledge)
    _draw_true_mos(ax, truth.mos)
    _draw_beliefs(ax, knowledge)
    if trajectory:
        tr = np.array(trajectory)
        sc = ax.scatter(tr[:, 1], tr[:, 2], c=tr[:, 0] - tr[0, 0], s=3, cmap="viridis", zorder=3)
        fig.colorbar(sc, ax=ax, shrink=0.6, label="robot time [s]")
    ax.plot(*mission.start[:2], "g^", ms=12, label="start", zorder=4)
    ax.add_patch(plt.Circle(mission.goal, mission.goal_tolerance, color="r", alpha=0.4, zorder=4))
    ax.plot(*mission.goal, "r*", ms=14, label="goal", zorder=4)
    _draw_decisions(ax, trajectory, report["decisions"])
    _draw_contacts(ax, trajectory, report.get("contacts", []))
    status = "reached the goal" if report["success"] else f"FAILED: {report['reason']}"
    ax.set_title(f"{report['scenario']} / {report['strategy']} / seed {report['seed']}: {status} in "
                 f"{report['mission_time']:.1f} s, {report['load_attempts']} load attempts, "
                 f"{report['collisions']} contacts", fontsize=10)
    ax.set_xlabel("x [m] (map frame)")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    ax.legend(loc="lower right", fontsize=8)
    ax.add_patch(Rectangle((0, 0), 0, 0, fc="tab:orange", alpha=0.6, label="belief region (95%)"))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _draw_map(ax, knowledge) -> None:
    """The static map (grey) over the explored area (light blue)."""
    grid = knowledge.static
    h, w = grid.shape
    ox, oy = grid.origin
    extent = (ox, ox + w * grid.resolution, oy, oy + h * grid.resolution)
    img = np.ones((h, w, 3))
    img[knowledge.explored.explored] = (0.85, 0.92, 1.0)
    img[grid.occupied] = (0.35, 0.35, 0.35)
    ax.imshow(img, origin="lower", extent=extent, interpolation="nearest")


def _draw_true_mos(ax, mos) -> None:
    """Each MO's true footprint (dashed), from ``truth/mos``."""
    from matplotlib.patches import Polygon

    for mo in mos:
        s = float(mo["size"])
        c, si = math.cos(mo["yaw"]), math.sin(mo["yaw"])
        corners = np.array([[-s / 2, -s / 2], [s / 2, -s / 2], [s / 2, s / 2], [-s / 2, s / 2]])
        rot = corners @ np.array([[c, si], [-si, c]]) + [mo["x"], mo["y"]]
        ax.add_patch(Polygon(rot, closed=True, fill=False, ec="k", ls="--", lw=1.0))
        ax.annotate(f"true MO {mo['marker_id']} (SR {mo['success_rate']:.1f})", (mo["x"], mo["y"]),
                    xytext=(4, -12), textcoords="offset points", fontsize=7, color="k")


def _draw_beliefs(ax, knowledge) -> None:
    """Each track's 95% belief region (filled) and the region the planner avoids (dotted)."""
    from matplotlib.patches import Polygon

    conf = knowledge.estimators.confidence
    margin = knowledge.mo_radius + knowledge.robot_radius
    colours = {"seen": "tab:orange", "bypassed": "tab:purple", "removed": "tab:green",
               "carried": "tab:green"}
    for t in knowledge.tracks.values():
        e = t.ellipse(conf)
        col = colours.get(t.state, "tab:orange")
        ax.add_patch(Polygon(e.boundary(64), closed=True, fc=col, alpha=0.6, ec=col))
        ax.add_patch(Polygon(e.boundary(64, margin), closed=True, fill=False, ec=col, ls=":"))
        ax.annotate(f"MO {t.marker_id}: {t.state}, {t.n_obs} obs, Beta({t.belief.alpha:g},{t.belief.beta:g})",
                    (t.mean[0], t.mean[1]), xytext=(6, 6), textcoords="offset points", fontsize=7,
                    color=col)


def _draw_decisions(ax, trajectory, decisions) -> None:
    """A diamond where each decision was taken, with its options' intervals and the choice."""
    for i, d in enumerate(decisions):
        xy = _position_at(trajectory, d["stamp"])
        if xy is None:
            continue
        ax.plot(*xy, "kD", ms=7, zorder=5)
        lines = [f"D{i + 1} t={d['stamp'] - trajectory[0][0]:.0f}s at MO {d['mo']}"]
        for name, (lo, hi) in d["options"].items():
            mark = "→" if name == d["choice"] else " "
            lines.append(f"{mark}{name}: [{_f(lo)}, {_f(hi)}] s")
        ax.annotate("\n".join(lines), xy, xytext=(10, -10 - 40 * (i % 3)), textcoords="offset points",
                    fontsize=7, family="monospace", zorder=6,
                    bbox=dict(boxstyle="round", fc="white", alpha=0.85),
                    arrowprops=dict(arrowstyle="-", color="k", lw=0.5))


def _draw_contacts(ax, trajectory, contacts) -> None:
    """A red cross where each contact began, with the running leaf."""
    for c in contacts:
        xy = _position_at(trajectory, c["stamp"])
        if xy is None:
            continue
        ax.plot(*xy, "rx", ms=9, mew=2, zorder=7)
        what = ", ".join(c.get("what") or []) or "?"
        ax.annotate(f"contact: {what} ({c.get('phase', '')})", xy, xytext=(6, 8),
                    textcoords="offset points", fontsize=7, color="tab:red", zorder=7)


def _position_at(trajectory, stamp):
    if not trajectory:
        return None
    tr = np.array(trajectory)
    i = int(np.clip(np.searchsorted(tr[:, 0], stamp), 0, len(tr) - 1))
    return tr[i, 1], tr[i, 2]


def _f(v) -> str:
    return "inf" if not math.isfinite(v) else f"{v:.1f}"
