"""``tree.html``: one self-contained page replaying the mission's tree, offline.

The page draws the tree (each node's name, type and ports, as in the tree file), replays the
statuses of its nodes over the mission on the robot clock (a time slider, play and pause, a
speed) and shows each decision, its options' cost intervals, utilities and choice, and the legs
executed after it, at the moment it was taken. Its data is embedded as JSON and its script and
style are inline: it needs no network and no server.

The page's state is in its DOM, for tools and tests: ``body[data-t]`` is the mission time shown
[s], each ``.node[data-uid]`` has ``data-status`` (``IDLE``, ``RUNNING``, ``SUCCESS``,
``FAILURE``) and the decision panel ``data-decision`` (its index, -1 before the first). A URL
fragment ``#t=12.5`` opens it at that mission time.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from namo_bt.observe.groot2 import STATUS_NAMES, StatusTrack

#: events marked on the time line, with the fields their label shows
MARKED_EVENTS = {"blockage": ("mo",), "load": ("mo", "success"), "unload": ("mo", "success"),
                 "mission_end": ("reason",)}


def page_data(track: StatusTrack, report: dict, events: list[dict]) -> dict[str, Any]:
    """What the page shows, as plain JSON: the nodes, the transitions [s of mission time],
    the decisions and the marked events."""
    t0 = track.first_stamp or 0.0
    end = max([t for t, _, _ in track.transitions] + [t0 + float(report.get("mission_time", 0.0))])
    nodes = [{"uid": n.uid, "tag": n.tag, "name": n.name, "kind": n.kind, "parent": n.parent,
              "depth": n.depth, "ports": n.ports} for n in track.uids.nodes]
    decisions = [{"t": round(float(d["stamp"]) - t0, 3), "mo": d.get("mo"),
                  "options": d.get("options", {}), "utilities": d.get("utilities", {}),
                  "choice": d.get("choice", ""), "legs": d.get("legs", []),
                  "strategy": d.get("strategy", ""), "recourse": d.get("recourse", {})}
                 for d in report.get("decisions", []) if "stamp" in d]
    marks = [{"t": round(float(e["t"]) - t0, 3), "event": e["event"],
              "text": ", ".join(f"{k}={e[k]}" for k in MARKED_EVENTS[e["event"]] if k in e)}
             for e in events if e.get("event") in MARKED_EVENTS]
    return {
        "title": f"{report.get('scenario', '')} / {report.get('strategy', '')} / seed {report.get('seed', '')}",
        "outcome": "goal reached" if report.get("success") else f"failed: {report.get('reason', '')}",
        "t0": t0, "end": round(end - t0, 3), "statuses": STATUS_NAMES, "nodes": nodes,
        "transitions": [[round(t - t0, 3), uid, s] for t, uid, s in track.transitions],
        "decisions": decisions, "marks": marks,
    }


def write_tree_html(path: Path, track: StatusTrack, report: dict, events: list[dict]) -> None:
    """Write the page for a mission: its tree's statuses from ``track``, its decisions from
    ``report``, its blockages, loads and end from ``events``."""
    from namo_bt.observe.plain import jsonable

    # an unbounded interval's "inf" stays a string: the page draws it to the end of the bar
    data = json.dumps(jsonable(page_data(track, report, events)), allow_nan=False)
    # "</" would end the script element early: JSON allows "<\/" for it
    Path(path).write_text(PAGE.replace("__DATA__", data.replace("</", "<\\/")), encoding="utf-8")


PAGE = r"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>namo-bt mission tree</title>
<style>
body { font: 13px/1.35 system-ui, sans-serif; margin: 0; color: #222; background: #fafafa; }
header { padding: 8px 14px; background: #263238; color: #eceff1; }
header h1 { font-size: 16px; margin: 0 0 2px 0; }
#controls { position: sticky; top: 0; background: #fff; border-bottom: 1px solid #ccc;
  padding: 8px 14px; z-index: 2; }
#controls button { min-width: 64px; }
#slider { width: 100%; margin: 6px 0 0 0; }
#marks { position: relative; height: 14px; margin: 0 8px; }
#marks span { position: absolute; top: 0; width: 3px; height: 12px; cursor: pointer; }
#marks .decision { background: #6a1b9a; } #marks .blockage { background: #ef6c00; }
#marks .load, #marks .unload { background: #1565c0; } #marks .mission_end { background: #000; }
main { display: flex; gap: 14px; padding: 10px 14px; align-items: flex-start; }
#tree { flex: 3; } #side { flex: 2; position: sticky; top: 90px; }
.node { margin: 2px 0; padding: 3px 8px; border-radius: 4px; border: 1px solid #bbb;
  border-left: 6px solid #bbb; background: #fff; }
.node .tag { color: #666; font-size: 11px; margin-right: 6px; }
.node .name { font-weight: 600; }
.node .ports { color: #555; font: 11px monospace; margin-left: 8px; }
.node[data-status=RUNNING] { border-left-color: #f9a825; background: #fff8e1; }
.node[data-status=SUCCESS] { border-left-color: #2e7d32; background: #e8f5e9; }
.node[data-status=FAILURE] { border-left-color: #c62828; background: #ffebee; }
.node[data-status=IDLE] { opacity: 0.75; }
.kids { margin-left: 22px; border-left: 1px dotted #999; padding-left: 6px; }
.panel { background: #fff; border: 1px solid #ccc; border-radius: 4px; padding: 8px 10px;
  margin-bottom: 10px; }
.panel h2 { font-size: 14px; margin: 0 0 6px 0; }
table { border-collapse: collapse; width: 100%; } td, th { padding: 2px 4px; text-align: left; }
.bar { position: relative; height: 10px; background: #eee; min-width: 120px; }
.bar span { position: absolute; top: 0; height: 10px; background: #7e57c2; }
tr.chosen td { font-weight: 700; } tr.chosen .bar span { background: #2e7d32; }
tr.recourse td { font-size: 85%; color: #555; padding-bottom: 6px; }
.legend span { display: inline-block; padding: 0 6px; margin-right: 4px; border-radius: 3px; }
</style></head>
<body data-t="0">
<header><h1 id="title"></h1><div id="outcome"></div></header>
<div id="controls">
  <button id="play">play</button>
  <label>speed <select id="speed"><option>1</option><option>5</option><option selected>20</option>
  <option>100</option></select>x</label>
  <span id="time"></span>
  <span class="legend"> <span style="background:#fff8e1">running</span><span style="background:#e8f5e9">success</span><span style="background:#ffebee">failure</span><span style="background:#eee">idle</span>
  marks: <span style="color:#6a1b9a">decision</span><span style="color:#ef6c00">blockage</span><span style="color:#1565c0">load/unload</span></span>
  <input id="slider" type="range" min="0" step="0.1" value="0">
  <div id="marks"></div>
</div>
<main><div id="tree"></div>
<div id="side"><div class="panel" id="decision" data-decision="-1"></div>
<div class="panel" id="events"><h2>events</h2><div id="eventlist"></div></div></div></main>
<script type="application/json" id="data">__DATA__</script>
<script>
"use strict";
const D = JSON.parse(document.getElementById("data").textContent);
const el = (tag, cls, text) => { const e = document.createElement(tag);
  if (cls) e.className = cls; if (text !== undefined) e.textContent = text; return e; };
document.getElementById("title").textContent = D.title;
document.getElementById("outcome").textContent = D.outcome + ", " + D.end.toFixed(1) + " s of robot time";
// the tree: one box a node, children indented under their parent
const boxes = {}, kids = {0: document.getElementById("tree")};
for (const n of D.nodes) {
  const box = el("div", "node"); box.dataset.uid = n.uid; box.dataset.status = "IDLE";
  box.title = n.kind + " " + n.tag + ", uid " + n.uid;
  box.append(el("span", "tag", n.tag), el("span", "name", n.name));
  const ports = Object.entries(n.ports).map(([k, v]) => k + "=" + v).join("  ");
  if (ports) box.append(el("span", "ports", ports));
  const wrap = el("div"); wrap.append(box);
  const sub = el("div", "kids"); wrap.append(sub);
  kids[n.parent].append(wrap); kids[n.uid] = sub; boxes[n.uid] = box;
}
const slider = document.getElementById("slider");
slider.max = D.end;
const marks = document.getElementById("marks");
function mark(t, cls, title) {
  const m = el("span", cls); m.style.left = (100 * t / Math.max(D.end, 1e-9)) + "%";
  m.title = title; m.onclick = () => show(t); marks.append(m);
}
D.marks.forEach(m => mark(m.t, m.event, m.event + " " + m.text));
// decisions last, on top of the blockage each one answers
D.decisions.forEach((d, i) => mark(d.t, "decision", "decision " + (i + 1) + " at MO " + d.mo + ": " + d.choice));
function statusesAt(t) {
  const s = {};
  for (const n of D.nodes) s[n.uid] = 0;
  for (const [tt, uid, st] of D.transitions) { if (tt > t + 1e-9) break; s[uid] = st; }
  return s;
}
const fmt = x => (typeof x === "number") ? x.toFixed(1) : String(x);
function showDecision(t) {
  let i = -1;
  D.decisions.forEach((d, j) => { if (d.t <= t + 1e-9) i = j; });
  const panel = document.getElementById("decision");
  if (String(i) === panel.dataset.decision && panel.childElementCount) return;
  panel.dataset.decision = i; panel.replaceChildren();
  if (i < 0) { panel.append(el("h2", "", "no decision yet"),
      el("div", "", D.decisions.length + " decisions in this mission")); return; }
  const d = D.decisions[i];
  panel.append(el("h2", "", "decision " + (i + 1) + " of " + D.decisions.length + " at t = " +
      d.t.toFixed(1) + " s: MO " + d.mo + " -> " + d.choice));
  const hi = Math.max(1e-9, ...Object.values(d.options).map(iv => Number(iv[1])).filter(isFinite));
  const table = el("table"); const head = el("tr");
  const expected = d.strategy === "expected";
  for (const h of ["option", expected ? "5-95% interval [s]" : "cost interval [s]", "",
                   expected ? "expected [s]" : "utility"]) head.append(el("th", "", h));
  table.append(head);
  for (const [name, iv] of Object.entries(d.options)) {
    const row = el("tr", name === d.choice ? "chosen" : "");
    const bar = el("div", "bar"); const span = el("span");
    const lo = Number(iv[0]), up = Number(iv[1]);
    // an unbounded interval ("inf": no way found) has no bar
    if (isFinite(lo)) { span.style.left = (100 * lo / hi) + "%";
      span.style.width = Math.max(1, 100 * ((isFinite(up) ? up : hi) - lo) / hi) + "%"; }
    bar.append(span); const cell = el("td"); cell.append(bar);
    row.append(el("td", "", name), el("td", "", "[" + fmt(iv[0]) + ", " + fmt(iv[1]) + "]"), cell,
               el("td", "", fmt(d.utilities[name] ?? "")));
    table.append(row);
    const terms = d.recourse[name];
    if (terms) {  // the recourse terms of the expected time
      const tr = el("tr", "recourse"); const td = el("td", "", Object.entries(terms)
          .filter(([, v]) => v !== null).map(([k, v]) => k + " " + (typeof v === "number" && Math.abs(v) < 1 ? v.toFixed(3) : fmt(v)))
          .join(", ") + " (times [s])");
      td.colSpan = 4; tr.append(td); table.append(tr);
    }
  }
  panel.append(table);
  if (d.legs.length) {
    const legs = el("table"); const lh = el("tr");
    for (const h of ["leg", "predicted [s]", "actual [s]"]) lh.append(el("th", "", h));
    legs.append(lh);
    for (const leg of d.legs) {
      const r = el("tr"); const p = leg.predicted ? "[" + fmt(leg.predicted[0]) + ", " + fmt(leg.predicted[1]) + "]" : "-";
      r.append(el("td", "", leg.name + (leg.ok === false ? " (cut short)" : "")), el("td", "", p), el("td", "", fmt(leg.actual)));
      legs.append(r);
    }
    panel.append(el("h2", "", "legs executed after it"), legs);
  }
}
function showEvents(t) {
  const list = document.getElementById("eventlist"); list.replaceChildren();
  const past = D.marks.filter(m => m.t <= t + 1e-9).slice(-8);
  for (const m of past) list.append(el("div", "", m.t.toFixed(1) + " s  " + m.event + " " + m.text));
}
function show(t) {
  t = Math.min(Math.max(Number(t) || 0, 0), D.end);
  slider.value = t;
  const s = statusesAt(t);
  for (const uid in boxes) boxes[uid].dataset.status = D.statuses[s[uid]] || "IDLE";
  document.body.dataset.t = t.toFixed(3);
  document.getElementById("time").textContent = "t = " + t.toFixed(1) + " s of " + D.end.toFixed(1) +
      " s (robot clock " + (D.t0 + t).toFixed(1) + " s)";
  showDecision(t); showEvents(t);
}
slider.addEventListener("input", () => show(slider.value));
let timer = null;
const play = document.getElementById("play");
play.onclick = () => {
  if (timer) { clearInterval(timer); timer = null; play.textContent = "play"; return; }
  if (Number(slider.value) >= D.end) show(0);
  play.textContent = "pause";
  timer = setInterval(() => {
    const t = Number(slider.value) + 0.1 * Number(document.getElementById("speed").value);
    show(t); if (t >= D.end) play.onclick();
  }, 100);
};
function fromFragment() {
  const m = /t=([0-9.]+)/.exec(location.hash);
  show(m ? m[1] : 0);
}
window.addEventListener("hashchange", fromFragment);
fromFragment();
</script></body></html>
"""
