"""The mission picture ``trajectory.png``: what happened and why, every symbol in the legend.

Drawn: the static map over the explored area; the paths planned (dashed) and the path driven
(the pose estimate, coloured by mission time); each MO's true footprint where the mission found
it and, when it was moved, where it ended, with an arrow; the executive's 95% belief regions as
the planner went around them (the belief at the decision for an MO moved since, the final belief
otherwise) with the region the robot's centre keeps out of; stock poses, failed loads and
contacts; each decision where it was taken with its options' intervals and the choice, a run of
identical decisions at one place as one box (``×59``). Labels are placed where they cover the
fewest other labels (:class:`_Labels`), so that a long failed mission stays readable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from namo_bt.observe.console import DecisionRun
from namo_bt.estimators import observation

#: belief-region colour by track state
STATE_COLOURS = {"seen": "tab:orange", "bypassed": "tab:purple", "removed": "tab:green",
                 "carried": "tab:green"}
MOVED = 0.05  # [m] an MO that ended farther than this from its start pose was moved
SAME_PLACE = 0.5  # [m] decisions this close, on the same MO with the same choice, share a box


def plot_trajectory(path, knowledge, mission, trajectory, truth, report, events=()) -> None:
    """Write the mission picture to ``path``.

    Args:
        path: the PNG to write
        knowledge: the executive's world model at the end (map, explored area, tracks)
        mission: the drawn mission (start, goal)
        trajectory: ``[(robot time [s], x, y)]`` of the pose estimate, one a tick
        truth: the :class:`~namo_bt.observe.recording.TruthRecorder` (MO poses at start and end)
        report: the mission's report (decisions, contacts, outcome)
        events: the mission's events, as in ``events.jsonl`` (plans, stock poses, loads)
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    events = list(events)
    grid = knowledge.static
    width, height = grid.occupied.shape[1] * grid.resolution, grid.occupied.shape[0] * grid.resolution
    map_w = 9.0  # [in] of the map axes
    fig = plt.figure(figsize=(map_w + 4.9, map_w * height / width + 1.6))
    fig_w, fig_h = fig.get_size_inches()
    ax = fig.add_axes((0.7 / fig_w, 0.9 / fig_h, map_w / fig_w, 1 - 1.5 / fig_h))
    legend = _Legend()
    t0 = trajectory[0][0] if trajectory else 0.0
    _draw_map(ax, knowledge, legend)
    ax.apply_aspect()
    labels = _Labels(fig, ax)
    _draw_plans(ax, events, legend)
    _draw_driven(fig, ax, trajectory, legend, labels)
    _draw_start_goal(ax, mission, legend, labels)
    _draw_true_mos(ax, truth.first_mos or truth.mos, truth.mos, legend, labels)
    _draw_beliefs(ax, knowledge, events, legend, labels)
    _draw_stock(ax, events, legend, labels)
    _draw_loads(ax, trajectory, events, legend, labels)
    _draw_contacts(ax, trajectory, report.get("contacts", []), t0, legend, labels)
    _draw_decisions(ax, trajectory, report["decisions"], events, t0, legend, labels)
    status = "reached the goal" if report["success"] else f"FAILED: {report['reason']}"
    ax.set_title(f"{report['scenario']} / {report['strategy']} / seed {report['seed']}: {status} in "
                 f"{report['mission_time']:.1f} s, {report['load_attempts']} load attempts, "
                 f"{report['collisions']} contacts", fontsize=10)
    ax.set_xlabel("x [m] (map frame)")
    ax.set_ylabel("y [m]")
    fig.legend(legend.handles, legend.names, loc="upper left", fontsize=8, frameon=False,
               bbox_to_anchor=((0.9 + map_w) / fig_w, 1 - 0.5 / fig_h))
    fig.savefig(path, dpi=110)
    plt.close(fig)


class _Legend:
    """The legend's entries, each symbol once, in the order they were drawn."""

    def __init__(self) -> None:
        self.handles: list = []
        self.names: list[str] = []

    def add(self, name: str, handle) -> None:
        if name not in self.names:
            self.names.append(name)
            self.handles.append(handle)

    def line(self, name: str, **style) -> None:
        from matplotlib.lines import Line2D

        self.add(name, Line2D([], [], **style))

    def patch(self, name: str, **style) -> None:
        from matplotlib.patches import Patch

        self.add(name, Patch(**style))


#: a label's alignment by the sign of its offset: x (1 right of its point, -1 left), y (1 above)
_ALIGN_X = {1: "left", -1: "right", 0: "center"}
_ALIGN_Y = {1: "bottom", -1: "top", 0: "center"}


@dataclass
class _Labels:
    """Places text boxes near their point where they overlap the fewest boxes placed before
    (and stay inside the map), with a leader line when moved away from it."""

    fig: object
    ax: object
    boxes: list = field(default_factory=list)

    #: offset directions, tried at growing distances [points]
    DIRECTIONS = ((1, 1), (1, -1), (-1, 1), (-1, -1), (1, 0), (-1, 0), (0, 1), (0, -1))
    DISTANCES = (8, 28, 56, 90, 130)

    def __post_init__(self) -> None:
        self.renderer = self.fig.canvas.get_renderer()  # type: ignore[attr-defined]

    def place(self, text: str, xy, **style):
        """Annotate ``xy`` (data coordinates) with ``text`` at the least covered offset."""
        inside = self.ax.get_window_extent(self.renderer)  # type: ignore[attr-defined]
        # the candidates are measured on two probe annotations (with and without the leader
        # line) moved from offset to offset, then the one chosen is made afresh: the same boxes
        # and the same picture as an annotation made and removed per candidate, at a fraction
        # of the cost (making one is most of a candidate's cost)
        probes: dict[bool, object] = {}
        best = None
        for r in self.DISTANCES:
            for dx, dy in self.DIRECTIONS:
                box = self._measure(probes, text, xy, (dx * r, dy * r), r, style)
                score = sum(_overlap(box, b) for b in self.boxes) + 4 * _outside(box, inside) + r
                if best is None or score < best[0]:
                    best = (score, (dx * r, dy * r), r, box)
            if best is not None and best[0] <= r:  # nothing covered at this distance
                break
        assert best is not None
        for probe in probes.values():
            probe.remove()  # type: ignore[attr-defined]
        self.boxes.append(best[3].expanded(1.05, 1.1))
        return self._annotation(text, xy, best[1], best[2], style)

    def _measure(self, probes: dict, text, xy, offset, r, style):
        """The window extent of ``text`` annotated at ``offset`` [points] (a probe annotation
        moved there: the same box as a new one)."""
        arrow = r > 8
        ann = probes.get(arrow)
        if ann is None:
            ann = probes[arrow] = self._annotation(text, xy, offset, r, style)
        else:
            dx, dy = offset
            ann.xyann = offset
            ann.set_horizontalalignment(_ALIGN_X[(dx > 0) - (dx < 0)])
            ann.set_verticalalignment(_ALIGN_Y[(dy > 0) - (dy < 0)])
        return ann.get_window_extent(self.renderer)

    def avoid(self, xy, size: float = 12.0) -> None:
        """Keep labels off a marker at ``xy`` (data coordinates), ``size`` points across."""
        from matplotlib.transforms import Bbox

        x, y = self.ax.transData.transform(xy)  # type: ignore[attr-defined]
        half = size * self.fig.dpi / 72.0 / 2  # type: ignore[attr-defined]
        self.boxes.append(Bbox([[x - half, y - half], [x + half, y + half]]))

    def _annotation(self, text, xy, offset, r, style):
        dx, dy = offset
        ha, va = _ALIGN_X[(dx > 0) - (dx < 0)], _ALIGN_Y[(dy > 0) - (dy < 0)]
        arrow = dict(arrowstyle="-", color="0.3", lw=0.6) if r > 8 else None
        style = {"bbox": dict(boxstyle="square,pad=0.15", fc="white", ec="none", alpha=0.75), **style}
        return self.ax.annotate(text, xy, xytext=offset, textcoords="offset points",  # type: ignore[attr-defined]
                                ha=ha, va=va, arrowprops=arrow, **style)


def _overlap(a, b) -> float:
    w = min(a.x1, b.x1) - max(a.x0, b.x0)
    h = min(a.y1, b.y1) - max(a.y0, b.y0)
    return w * h if w > 0 and h > 0 else 0.0


def _outside(box, frame) -> float:
    return box.width * box.height - _overlap(box, frame)


def _draw_map(ax, knowledge, legend: _Legend) -> None:
    """The static map (grey) over the explored area (light blue); the limits are the map's."""
    grid = knowledge.static
    h, w = grid.shape
    ox, oy = grid.origin
    extent = (ox, ox + w * grid.resolution, oy, oy + h * grid.resolution)
    # RGBA bytes, not float RGB: savefig resamples the image to the figure's pixels, which
    # from float RGB was a 63 MB transient (traced), from bytes 35 MB (docs/results.md, the soak)
    img = np.full((h, w, 4), 255, dtype=np.uint8)
    img[knowledge.explored.explored, :3] = (217, 235, 255)  # (0.85, 0.92, 1.0)
    img[grid.occupied, :3] = (89, 89, 89)  # 0.35 grey
    ax.imshow(img, origin="lower", extent=extent, interpolation="nearest")
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    legend.patch("walls, shelves (static map)", fc=(0.35, 0.35, 0.35))
    legend.patch("explored (seen by the camera)", fc=(0.85, 0.92, 1.0), ec="0.7")
    legend.patch("never seen", fc="white", ec="0.7")


def _draw_plans(ax, events, legend: _Legend) -> None:
    """Every path planned (thin dashed), the first one to the goal a little stronger."""
    plans = [e for e in events if e["event"] == "plan" and e.get("ok") and e.get("vertices")]
    for i, e in enumerate(plans):
        v = np.asarray(e["vertices"], dtype=float)
        ax.plot(v[:, 0], v[:, 1], ls="--", color="tab:blue", lw=1.2 if i == 0 else 0.8,
                alpha=0.8 if i == 0 else 0.5, zorder=2)
    if plans:
        legend.line("planned path (each plan)", ls="--", color="tab:blue")


def _draw_driven(fig, ax, trajectory, legend: _Legend, labels: _Labels) -> None:
    """The path driven, from the pose estimate, coloured by mission time, and where it ended."""
    if not trajectory:
        return
    tr = np.array(trajectory)
    ax.plot(tr[:, 1], tr[:, 2], color="0.4", lw=0.5, zorder=3)
    sc = ax.scatter(tr[:, 1], tr[:, 2], c=tr[:, 0] - tr[0, 0], s=3, cmap="viridis", zorder=3)
    box = ax.get_position()
    cax = fig.add_axes((box.x1 + 0.012, box.y0, 0.012, box.height * 0.45))
    fig.colorbar(sc, cax=cax, label="mission time [s]")
    ax.plot(tr[-1, 1], tr[-1, 2], "o", mfc="none", mec="k", ms=10, mew=1.5, zorder=6)
    labels.avoid((tr[-1, 1], tr[-1, 2]), 24)
    legend.line("driven path (pose estimate),\ncolour: mission time", ls="", marker="o", ms=3,
                color=matplotlib_colour(0.5))
    legend.line("robot at the end", ls="", marker="o", mfc="none", mec="k", ms=9, mew=1.5)


def matplotlib_colour(fraction: float):
    """The viridis colour at ``fraction`` of the time scale (the legend's sample)."""
    import matplotlib

    return matplotlib.colormaps["viridis"](fraction)


def _draw_start_goal(ax, mission, legend: _Legend, labels: _Labels) -> None:
    import matplotlib.pyplot as plt

    ax.plot(*mission.start[:2], "g^", ms=12, zorder=6)
    ax.add_patch(plt.Circle(mission.goal, mission.goal_tolerance, color="r", alpha=0.3, zorder=4))
    ax.plot(*mission.goal, "r*", ms=14, zorder=6)
    labels.avoid(mission.start[:2], 14)
    labels.avoid(mission.goal, 16)
    legend.line("start", ls="", marker="^", color="g", ms=9)
    legend.line(f"goal (within {mission.goal_tolerance:.2f} m)", ls="", marker="*", color="r", ms=11)


def _square(mo: dict) -> np.ndarray:
    s = float(mo["size"])
    c, si = math.cos(mo["yaw"]), math.sin(mo["yaw"])
    corners = np.array([[-s / 2, -s / 2], [s / 2, -s / 2], [s / 2, s / 2], [-s / 2, s / 2]])
    return corners @ np.array([[c, si], [-si, c]]) + [mo["x"], mo["y"]]


def _draw_true_mos(ax, first: list, final: list, legend: _Legend, labels: _Labels) -> None:
    """Each MO's true footprint where the mission found it (dashed) and, when moved, where it
    ended (solid) with an arrow from one to the other (``truth/mos``, evaluation only)."""
    from matplotlib.patches import FancyArrowPatch, Polygon

    final_by_id = {mo["marker_id"]: mo for mo in final}
    for mo in first:
        ax.add_patch(Polygon(_square(mo), closed=True, fill=False, ec="k", ls="--", lw=1.0, zorder=5))
        labels.avoid((mo["x"], mo["y"]), 20)
        labels.place(f"MO {mo['marker_id']} (true SR {mo['success_rate']:.1f})", (mo["x"], mo["y"]),
                     fontsize=7, color="k", zorder=8)
        end = final_by_id.get(mo["marker_id"], mo)
        if math.hypot(end["x"] - mo["x"], end["y"] - mo["y"]) > MOVED:
            ax.add_patch(Polygon(_square(end), closed=True, fill=False, ec="k", lw=1.4, zorder=5))
            ax.add_patch(FancyArrowPatch((mo["x"], mo["y"]), (end["x"], end["y"]), arrowstyle="-|>",
                                         mutation_scale=14, color="k", lw=1.2, zorder=5))
            labels.place(f"MO {mo['marker_id']} at the end", (end["x"], end["y"]), fontsize=7,
                         color="k", zorder=8)
            legend.line("MO at the end (truth), arrow: moved", ls="-", marker="s", mfc="none",
                        color="k", ms=9)
    if first:
        legend.line("MO where the mission found it (truth)", ls="", marker="s", mfc="none",
                    mec="k", ms=9, markeredgewidth=1.0)


def _planned_beliefs(knowledge, events) -> list[tuple[int, str, np.ndarray, np.ndarray, str]]:
    """(id, state, mean, cov, when) of each region the planner went around: a moved MO's
    belief at the last decision before it moved, and every track's final belief."""
    out = []
    last_estimate: dict[int, dict] = {}
    for e in events:
        if e["event"] == "estimate":
            last_estimate.update({int(k): b for k, b in (e.get("beliefs") or {}).items()})
    for mo_id, t in sorted(knowledge.tracks.items()):
        if t.state in ("removed", "carried") and mo_id in last_estimate:
            b = last_estimate[mo_id]
            out.append((mo_id, "seen", np.asarray(b["mean"]), np.asarray(b["cov"]), "at the decision"))
        out.append((mo_id, t.state, t.mean, t.cov, "at the end"))
    return out


def _draw_beliefs(ax, knowledge, events, legend: _Legend, labels: _Labels) -> None:
    """Each belief region the planner went around (filled, 95%) and the region the robot's
    centre keeps out of (dotted: dilated by the MO radius and the clearance)."""
    from matplotlib.patches import Polygon

    conf = knowledge.estimators.confidence
    margin = knowledge.mo_radius + knowledge.clearance
    for mo_id, state, mean, cov, when in _planned_beliefs(knowledge, events):
        e = observation.belief_ellipse(mean, cov, conf)
        col = STATE_COLOURS.get(state, "tab:orange")
        ax.add_patch(Polygon(e.boundary(64), closed=True, fc=col, alpha=0.55, ec=col, zorder=4))
        if state != "carried":
            ax.add_patch(Polygon(e.boundary(64, margin), closed=True, fill=False, ec=col, ls=":",
                                 zorder=4))
        labels.avoid((mean[0], mean[1]), 10)
        t = knowledge.tracks[mo_id]
        text = (f"MO {mo_id} belief {when}: {state}, {t.n_obs} obs, "
                f"Beta({t.belief.alpha:g}, {t.belief.beta:g})" if when == "at the end"
                else f"MO {mo_id} belief {when}")
        labels.place(text, (mean[0], mean[1]), fontsize=7, color=col, zorder=8)
        legend.patch(f"belief region ({100 * conf:.0f}%), {state}", fc=col, alpha=0.55)
    if knowledge.tracks:
        legend.line("kept out of by the robot's centre\n(belief + MO radius + clearance)", ls=":",
                    color="0.3")


def _draw_stock(ax, events, legend: _Legend, labels: _Labels) -> None:
    """Each stock pose taken for an MO (a green cross)."""
    for e in events:
        if e["event"] == "stock" and e.get("ok"):
            ax.plot(e["x"], e["y"], "P", color="tab:green", mec="k", ms=10, zorder=6)
            labels.avoid((e["x"], e["y"]))
            labels.place(f"stock pose for MO {e['mo']}", (e["x"], e["y"]), fontsize=7,
                         color="tab:green", zorder=8)
            legend.line("stock pose (where a removed MO is put)", ls="", marker="P",
                        color="tab:green", mec="k", ms=9)


def _draw_loads(ax, trajectory, events, legend: _Legend, labels: _Labels) -> None:
    """Where load attempts failed (a magenta X), counted per place."""
    places: list[list] = []  # [xy, count, mo]
    for e in events:
        if e["event"] != "load" or not e.get("attempted") or e.get("success"):
            continue
        xy = _position_at(trajectory, e.get("stamp", e["t"]))
        if xy is None:
            continue
        for place in places:
            if math.dist(place[0], xy) < SAME_PLACE and place[2] == e["mo"]:
                place[1] += 1
                break
        else:
            places.append([xy, 1, e["mo"]])
    for xy, count, mo in places:
        ax.plot(*xy, "X", color="m", mec="k", ms=9, zorder=7)
        labels.avoid(xy)
        labels.place(f"{count} failed load{'s' if count > 1 else ''} of MO {mo}", xy, fontsize=7,
                     color="m", zorder=8)
        legend.line("load attempt failed", ls="", marker="X", color="m", mec="k", ms=9)


def _draw_contacts(ax, trajectory, contacts, t0: float, legend: _Legend, labels: _Labels) -> None:
    """A red cross where each contact began, with what was touched and the running leaf."""
    for c in contacts:
        xy = _position_at(trajectory, c["stamp"])
        if xy is None:
            continue
        ax.plot(*xy, "rx", ms=9, mew=2, zorder=7)
        labels.avoid(xy)
        what = ", ".join(c.get("what") or []) or "?"
        phase = f", {c['phase']}" if c.get("phase") else ""
        labels.place(f"contact t={c['stamp'] - t0:.0f} s: {what}{phase}", xy, fontsize=7,
                     color="tab:red", zorder=8)
        legend.line("contact with a wall or an MO (truth)", ls="", marker="x", color="r", mew=2, ms=9)


def _group_decisions(trajectory, decisions, events=()) -> list[DecisionRun]:
    """The decisions' boxes: runs of repeated decisions (the console's collapse,
    :class:`~namo_bt.observe.console.DecisionRun`), each split where the robot had moved
    :data:`SAME_PLACE` or more from where its first was taken (``place``); a run had no way to
    the goal when one of its options was infinite everywhere or a plan failed (``events``)
    between its first and its last decision."""
    groups: list[DecisionRun] = []
    for i, d in enumerate(decisions):
        xy = _position_at(trajectory, d["stamp"])
        if xy is None:
            continue
        last = groups[-1] if groups else None
        if (last is not None and last.place is not None and last.index + last.count == i
                and last.takes(d) and math.dist(last.place, xy) < SAME_PLACE):
            last.add(d)
        else:
            groups.append(DecisionRun(i, [d], place=xy))
    failed = [e["t"] for e in events if e["event"] == "plan" and not e.get("ok")]
    for g in groups:
        lo, hi = g.decisions[0]["stamp"], g.decisions[-1]["stamp"]
        g.no_way = g.no_way or any(lo <= t <= hi for t in failed)
    return groups


def _decision_text(group: DecisionRun, t0: float) -> str:
    d, n = group.decisions[0], group.count
    if n == 1:
        head = f"D{group.index + 1} t={d['stamp'] - t0:.0f} s, MO {d['mo']}"
    else:
        last = group.decisions[-1]
        head = (f"D{group.index + 1}–D{group.index + n} ×{n}, t={d['stamp'] - t0:.0f}–"
                f"{last['stamp'] - t0:.0f} s, MO {d['mo']}")
    lines = [head]
    for name, (lo, hi) in d["options"].items():
        mark = "→" if name == d["choice"] else " "
        lines.append(f"{mark}{name}: [{_f(lo)}, {_f(hi)}] s")
    if not d["options"]:
        lines.append(f"→{d['choice']} (no intervals: {d.get('strategy') or '?'} strategy)")
    if n > 1:
        lines.append(group.reason())
    return "\n".join(lines)


def _draw_decisions(ax, trajectory, decisions, events, t0: float, legend: _Legend,
                    labels: _Labels) -> None:
    """A diamond where each decision was taken, and a box with its options' intervals and the
    choice (→), one box for a run of identical decisions at one place."""
    boxes = [(g, g.place) for g in _group_decisions(trajectory, decisions, events) if g.place is not None]
    for _, xy in boxes:
        ax.plot(*xy, "kD", ms=7, zorder=7)
        labels.avoid(xy)
    for g, xy in boxes:
        labels.place(_decision_text(g, t0), xy, fontsize=7, family="monospace", zorder=9,
                     bbox=dict(boxstyle="round", fc="white", alpha=0.9))
    if boxes:
        legend.line("decision (box: options' cost intervals [s],\n→ the choice; ×n: n in a row here)", ls="",
                    marker="D", color="k", ms=7)


def _position_at(trajectory, stamp):
    if not trajectory:
        return None
    tr = np.array(trajectory)
    i = int(np.clip(np.searchsorted(tr[:, 0], float(stamp)), 0, len(tr) - 1))
    return float(tr[i, 1]), float(tr[i, 2])


def _f(v) -> str:
    v = float(v)
    return "inf" if not math.isfinite(v) else f"{v:.1f}"
