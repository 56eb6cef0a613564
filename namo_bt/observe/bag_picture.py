"""A picture of ``mission.mcap`` read back, in the panels of the Foxglove layout
(``docs/foxglove/namo.json``), drawn with matplotlib: no Foxglove viewer runs on this project's
machines, so this is how the README shows what the layout shows (it is not a screenshot of one).

- left, the 3D panel seen from above in the ``map`` frame: ``/map``, ``/explored``, the path
  driven (``/tf`` ``odom -> base_link``), the pose with its 95% position region (``/pose``), the
  scan at that moment in the ``laser`` frame (``/scan``), the planned paths (``/plan``) and the
  MOs' markers (``/mos``: belief, keep-out outline, label, stock poses);
- right, the raw-messages panel of the last ``/decisions`` and the plot of ``/distance`` against
  mission time.

Usage: ``python -m namo_bt.observe.bag_picture RUN/mission.mcap OUT.png [--at SECONDS]``
(``--at``: the moment shown [s of the robot clock]; default the bag's end).

The bag is read with the ``mcap`` package and decoded with the project's ROS 2 codec
(:mod:`namo_bt.transport.ros2`), by the schema names the bag gives.
"""

from __future__ import annotations

import argparse
import json
import math
import textwrap
from pathlib import Path
from typing import Any

import numpy as np

from namo_bt.transport import ros2


def read_bag(path: Path) -> dict[str, list[tuple[float, Any]]]:
    """Every message of the bag by topic: ``[(log time [s], message)]`` in log-time order."""
    from mcap.reader import make_reader

    out: dict[str, list[tuple[float, Any]]] = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
            assert schema is not None
            out.setdefault(channel.topic, []).append((message.log_time * 1e-9, ros2.deserialise(schema.name, message.data, 1 << 26)))
    return out


def _last(items: list[tuple[float, Any]], at: float) -> Any:
    before = [m for t, m in items if t <= at + 1e-9]
    return before[-1] if before else None


def _yaw(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _grid(msg) -> tuple[np.ndarray, tuple[float, float, float, float]]:
    info = msg.info
    cells = np.asarray(msg.data, dtype=np.int8).reshape(info.height, info.width)
    x0, y0 = info.origin.position.x, info.origin.position.y
    return cells, (x0, x0 + info.width * info.resolution, y0, y0 + info.height * info.resolution)


def _rgba(c) -> tuple[float, float, float, float]:
    return (c.r, c.g, c.b, c.a)


def render(bag: Path, png: Path, at: float | None = None) -> float:
    """Draw the bag at robot time ``at`` [s] (None: its end) into ``png``; returns ``at``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    topics = read_bag(bag)
    end = max(items[-1][0] for items in topics.values())
    at = end if at is None else float(at)
    fig = plt.figure(figsize=(15.5, 8.2))
    ax = fig.add_axes((0.04, 0.07, 0.56, 0.85))
    ax.set_facecolor("#202020")
    # /map, then /explored over it (cells the camera has seen), as the 3D panel draws them
    cells, extent = _grid(topics["/map"][0][1])
    ax.imshow(np.where(cells == 100, 0.06, 0.62), cmap="gray", vmin=0, vmax=1, origin="lower",
              extent=extent, interpolation="nearest", zorder=1)
    explored = _last(topics.get("/explored", []), at)
    if explored is not None:
        seen, ext = _grid(explored)
        overlay = np.zeros((*seen.shape, 4))
        overlay[seen == 0] = (0.35, 0.6, 1.0, 0.35)
        ax.imshow(overlay, origin="lower", extent=ext, interpolation="nearest", zorder=2)
    # /plan: every path planned so far, the latest solid
    plans = [m for t, m in topics.get("/plan", []) if t <= at + 1e-9]
    for i, p in enumerate(plans):
        xy = np.array([(s.pose.position.x, s.pose.position.y) for s in p.poses])
        last = i == len(plans) - 1
        ax.plot(xy[:, 0], xy[:, 1], "-" if last else "--", color="#40c0ff", lw=2.0 if last else 1.0,
                alpha=1.0 if last else 0.6, zorder=4, label="/plan (latest solid)" if last else None)
    # /tf odom -> base_link: the path driven and the pose at `at`
    driven = [(t, tf) for t, m in topics["/tf"] for tf in m.transforms if tf.child_frame_id == "base_link"]
    xy = np.array([(tf.transform.translation.x, tf.transform.translation.y) for t, tf in driven if t <= at + 1e-9])
    if len(xy):
        ax.plot(xy[:, 0], xy[:, 1], color="#ffd040", lw=1.6, zorder=5, label="/tf base_link (path driven)")
    # /scan at `at`, placed by the pose of the same tick (laser at the base's centre)
    pose = _last(topics["/pose"], at)
    scan = _last(topics.get("/scan", []), at)
    if pose is not None:
        p, q = pose.pose.pose.position, pose.pose.pose.orientation
        th = _yaw(q)
        if scan is not None:
            r = np.asarray(scan.ranges, dtype=float)
            a = th + scan.angle_min + scan.angle_increment * np.arange(len(r))
            ok = np.isfinite(r) & (r < scan.range_max)
            ax.scatter(p.x + r[ok] * np.cos(a[ok]), p.y + r[ok] * np.sin(a[ok]), s=3, color="#ff4040",
                       zorder=6, label="/scan")
        cov = np.asarray(pose.pose.covariance, dtype=float).reshape(6, 6)[:2, :2]
        vals, vecs = np.linalg.eigh(cov)
        u = np.linspace(0, 2 * math.pi, 48)
        ring = (vecs @ (np.sqrt(np.maximum(vals, 0) * 5.991)[:, None] * np.array([np.cos(u), np.sin(u)]))).T
        ax.add_patch(Polygon(ring + [p.x, p.y], closed=True, fc="#4080ff", alpha=0.5, zorder=7))
        ax.arrow(p.x, p.y, 0.45 * math.cos(th), 0.45 * math.sin(th), width=0.05, color="#4080ff", zorder=8,
                 label="/pose (95% region)")
    # /mos: the markers as the 3D panel draws them (line strips, texts, spheres)
    mos = _last(topics.get("/mos", []), at)
    for m in mos.markers if mos is not None else []:
        if m.action != 0:
            continue
        if m.type == 4:  # LINE_STRIP
            pts = np.array([(pt.x, pt.y) for pt in m.points])
            ax.plot(pts[:, 0], pts[:, 1], color=_rgba(m.color), lw=2.0 if m.ns == "belief" else 1.0,
                    ls="-" if m.ns == "belief" else ":", zorder=6)
        elif m.type == 9:  # TEXT_VIEW_FACING
            ax.text(m.pose.position.x, m.pose.position.y + 0.25, m.text, color=_rgba(m.color)[:3], fontsize=8,
                    ha="center", zorder=9, bbox={"fc": "#202020", "ec": "none", "alpha": 0.7})
        elif m.type == 2:  # SPHERE
            ax.plot(m.pose.position.x, m.pose.position.y, "o", ms=9, color=_rgba(m.color)[:3], zorder=7)
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    extra = [Patch(fc=(0.35, 0.6, 1.0, 0.35), label="/explored (seen by the camera)"),
             Line2D([], [], color="tab:orange", lw=2, label="/mos belief (95%), coloured by state"),
             Line2D([], [], color="tab:orange", lw=1, ls=":", label="/mos keep-out (belief + MO radius + clearance)")]
    handles, _ = ax.get_legend_handles_labels()
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (map frame)")
    ax.set_ylabel("y [m]")
    ax.set_title(f"3D panel, from above: /map /explored /plan /tf /scan /pose /mos at t = {at:.1f} s", fontsize=10)
    ax.legend(handles=handles + extra, loc="lower left", fontsize=8, facecolor="#303030", labelcolor="w",
              framealpha=0.8)
    # raw messages: the last decision
    raw = fig.add_axes((0.63, 0.45, 0.35, 0.47))
    raw.axis("off")
    decision = _last(topics.get("/decisions", []), at)
    text = "(no decision yet)" if decision is None else json.dumps(
        {k: v for k, v in json.loads(decision.data).items() if k in ("t", "mo", "options", "utilities", "choice", "strategy")},
        indent=1)
    lines = [w for line in text.splitlines() for w in textwrap.wrap(line, 62, subsequent_indent="    ") or [""]]
    raw.text(0.0, 1.0, "\n".join(lines[:26]), family="monospace", fontsize=8, va="top")
    raw.set_title("Raw Messages: /decisions.data (the last decision)", fontsize=10, loc="left")
    # the plot: distance against mission time
    plot = fig.add_axes((0.66, 0.07, 0.32, 0.3))
    dist = np.array([(t, m.data) for t, m in topics.get("/distance", [])])
    if len(dist):
        plot.plot(dist[:, 0], dist[:, 1], color="tab:blue", label="/distance.data [m]")
    plot.axvline(at, color="0.4", lw=1, ls="--")
    plot.set_xlabel("mission time [s] (robot clock)")
    plot.set_ylabel("distance driven [m]")
    plot.set_title("Plot: distance against mission time", fontsize=10, loc="left")
    plot.grid(alpha=0.3)
    plot.legend(fontsize=8)
    fig.suptitle(f"{bag.name} read back ({sum(len(v) for v in topics.values())} messages), drawn with "
                 "matplotlib in the Foxglove layout's panels (docs/foxglove/namo.json): not a Foxglove screenshot",
                 fontsize=10)
    fig.savefig(png, dpi=100)
    plt.close(fig)
    return at


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m namo_bt.observe.bag_picture",
                                 description="Draw a mission.mcap in the panels of the Foxglove layout.")
    ap.add_argument("bag", type=Path)
    ap.add_argument("png", type=Path)
    ap.add_argument("--at", type=float, default=None, help="robot time shown [s] (default: the end)")
    args = ap.parse_args(argv)
    render(args.bag, args.png, args.at)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
