"""trajectory.png: runs of identical decisions in one box, moved MOs at both poses, every
symbol in the legend."""

from __future__ import annotations

import types

import numpy as np
from fixtures_world import corridor_grid, knowledge

from namo_bt.observe import plots


def _decision(t: float, mo: int = 7, choice: str = "bypass") -> dict:
    return {"stamp": t, "mo": mo, "options": {}, "utilities": {}, "choice": choice, "strategy": "bypass"}


TRAJECTORY = [(0.1 * i, 1.0 + 0.001 * (i % 7), 1.0) for i in range(3000)]  # a robot standing 300 s


def test_a_run_of_identical_decisions_at_one_place_is_one_box_with_the_count_and_reason():
    decisions = [_decision(1.2 + 5.1 * i) for i in range(59)] + [_decision(299.0, choice="remove:7")]
    events = [{"t": d["stamp"], "event": "plan", "ok": False} for d in decisions]
    groups = plots._group_decisions(TRAJECTORY, decisions, events)
    assert [len(g.decisions) for g in groups] == [59, 1]
    text = plots._decision_text(groups[0], 0.0)
    assert text.splitlines() == ["D1–D59 ×59, t=1–297 s, MO 7",
                                 "→bypass (no intervals: bypass strategy)",
                                 "no way to the goal: waiting for one"]
    assert plots._decision_text(groups[1], 0.0).startswith("D60 t=299 s, MO 7")


def test_the_picture_collapses_the_runs_the_console_collapses():
    """One collapse (console.DecisionRun): the same MO and choice with other intervals is another
    decision, in the console and in the picture; a repeat is one box only where it was taken."""
    from namo_bt.observe.console import Console

    def decision(t, lo):
        return dict(_decision(t), t=t, event="decision", options={"bypass": [lo, lo + 10.0]},
                    utilities={"bypass": lo})

    decisions = [decision(1.0, 30.0), decision(6.0, 30.0), decision(11.0, 31.0)]
    lines: list[str] = []
    console = Console(lines.append)
    console.start(0.0)
    for d in decisions:
        console.event(d)
    console.flush()
    assert sum("decision at MO 7:" in line for line in lines) == 2 and "2 times" in lines[1]
    assert [g.count for g in plots._group_decisions(TRAJECTORY, decisions)] == [2, 1]
    moved = [(t, x + (3.0 if t > 3.0 else 0.0), y) for t, x, y in TRAJECTORY]
    assert [g.count for g in plots._group_decisions(moved, decisions)] == [1, 1, 1]


def _picture_inputs():
    k = knowledge(corridor_grid(6.0, 3.0), mos={7: (1.0, 2.0), 8: (4.0, 1.5)})
    k.tracks[7].state = "removed"
    first = [{"marker_id": 7, "x": 3.0, "y": 1.5, "yaw": 0.0, "size": 0.45, "success_rate": 0.7},
             {"marker_id": 8, "x": 4.0, "y": 1.5, "yaw": 0.0, "size": 0.45, "success_rate": 0.2}]
    final = [dict(first[0], x=1.0, y=2.0), first[1]]
    events = [{"t": 0.1, "event": "plan", "ok": True, "vertices": [[0.5, 1.0], [5.5, 1.0]]},
              {"t": 1.0, "event": "estimate", "beliefs": {"7": {"mean": [3.0, 1.5], "cov": np.eye(2) * 1e-3}}},
              {"t": 3.0, "event": "load", "mo": 7, "attempted": True, "success": False, "stamp": 3.0},
              {"t": 5.0, "event": "stock", "mo": 7, "x": 1.0, "y": 2.0, "ok": True}]
    report = {"scenario": "corridor", "strategy": "namounc", "seed": 0, "success": True, "reason": "",
              "mission_time": 10.0, "load_attempts": 2, "collisions": 1,
              "decisions": [{"stamp": 1.0, "mo": 7, "options": {"bypass": ["inf", "inf"], "remove:7": [9.0, 20.0]},
                             "utilities": {}, "choice": "remove:7"}],
              "contacts": [{"stamp": 4.0, "phase": "carry", "what": ["wall"]}]}
    mission = types.SimpleNamespace(start=(0.5, 1.0, 0.0), goal=(5.5, 1.0), goal_tolerance=0.3)
    trajectory = [(0.1 * i, 0.5 + 0.05 * i, 1.0) for i in range(100)]
    return k, mission, trajectory, types.SimpleNamespace(first_mos=first, mos=final), report, events


def test_moved_mos_are_drawn_at_both_poses_and_the_beliefs_planned_around_are_labelled():
    k, *_, events = _picture_inputs()
    beliefs = plots._planned_beliefs(k, events)
    assert [(b[0], b[1], b[4]) for b in beliefs] == [(7, "seen", "at the decision"), (7, "removed", "at the end"),
                                                     (8, "seen", "at the end")]


def test_the_picture_has_a_legend_entry_for_every_symbol(tmp_path, monkeypatch):
    names: list[str] = []
    real = plots._Legend.add
    monkeypatch.setattr(plots._Legend, "add", lambda self, name, handle: (names.append(name), real(self, name, handle)))
    k, mission, trajectory, truth, report, events = _picture_inputs()
    plots.plot_trajectory(tmp_path / "t.png", k, mission, trajectory, truth, report, events)
    assert (tmp_path / "t.png").stat().st_size > 20_000
    for symbol in ("planned path", "driven path", "start", "goal", "MO where the mission found it",
                   "MO at the end", "belief region (95%), seen", "belief region (95%), removed",
                   "kept out of", "stock pose", "load attempt failed", "contact", "decision"):
        assert any(n.startswith(symbol) for n in names), (symbol, names)


def test_labels_leave_one_annotation_each_with_the_box_they_were_placed_by():
    # the candidates of a label are measured on probe annotations: none may stay on the axes,
    # and the box a label is placed by (that later labels avoid) is its annotation's own
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from namo_bt.observe.plots import _Labels

    fig, ax = plt.subplots(figsize=(6, 6))
    ax.set_xlim(0, 10)
    ax.set_ylim(0, 10)
    labels = _Labels(fig, ax)
    anns = [labels.place(f"label number {i}", (5.0, 5.0), fontsize=7) for i in range(10)]
    assert list(ax.texts) == anns
    for ann, box in zip(anns, labels.boxes, strict=True):
        assert ann.get_window_extent(labels.renderer).expanded(1.05, 1.1).bounds == box.bounds
    plt.close(fig)
