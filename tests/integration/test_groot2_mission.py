"""A whole room mission watched as behaviour-tree users watch it (issue 13 parts 1-3):
``namo-mission --groot PORT`` served live to the tests' Groot2 client, its ``tree.btlog`` read
by the tests' reader, its ``tree.html`` opened in a real headless Chromium.

One mission with the Groot2 server (and a client asking all along) and one without run once
for the module: the server must not change the mission.
"""

from __future__ import annotations

import io
import json
import os
import re
import threading
import time

import pytest

from groot_clients import Chromium, GrootClient, chromium, read_btlog, statuses_at, uids_of
from namo_bt.mission import EXIT_SUCCESS, MissionOptions, run_mission
from test_groot2 import free_port

STATUS = {0: "IDLE", 1: "RUNNING", 2: "SUCCESS", 3: "FAILURE"}


class Watcher(threading.Thread):
    """A Groot2 client asking FULLTREE once, then STATUS every 20 ms (and one malformed request)
    until told to stop; at most 60 s."""

    def __init__(self, port: int):
        super().__init__(daemon=True)
        self.port, self.stop = port, threading.Event()
        self.xml = ""
        self.seen: set[tuple[int, int]] = set()
        self.replies = 0
        self.error = b""

    def run(self) -> None:
        client = GrootClient(self.port, timeout=30.0)  # the robot process starts first
        try:
            self.xml = client.tree()
            self.replies += 1
            deadline = time.monotonic() + 60.0
            while not self.stop.is_set() and time.monotonic() < deadline:
                try:
                    self.seen |= set(client.statuses())
                except TimeoutError:
                    break  # the mission ended and the server with it
                self.replies += 1
                if self.replies == 20:
                    self.error = client.raw([b"\x02S\x00"])[1]
                time.sleep(0.02)
        finally:
            client.close()


@pytest.fixture(scope="module")
def room(tmp_path_factory):
    base = tmp_path_factory.mktemp("groot-room")
    port = free_port()
    watcher = Watcher(port)
    watcher.start()
    try:
        watched = run_mission(MissionOptions(scenario="room", seed=1, out=base / "watched",
                                             quiet=True, groot=port))
    finally:
        watcher.stop.set()
        watcher.join(timeout=40)
    plain = run_mission(MissionOptions(scenario="room", seed=1, out=base / "plain", quiet=True))
    return watched, plain, watcher



def test_the_groot2_server_does_not_change_the_mission(room):
    watched, plain, watcher = room
    assert watched.exit_code == plain.exit_code == EXIT_SUCCESS
    assert watcher.replies > 20, "the client was answered all along the mission"
    wall = {"deliberation_time", "wall_time", "groot"}
    assert {k: v for k, v in watched.report.items() if k not in wall} == \
        {k: v for k, v in plain.report.items() if k not in wall}
    assert read_btlog(watched.out / "tree.btlog").transitions == \
        read_btlog(plain.out / "tree.btlog").transitions, "the same statuses at the same robot times"


def test_the_mission_served_its_tree_and_statuses_and_counted_the_bad_request(room):
    watched, _, watcher = room
    uids = uids_of(watcher.xml)
    assert {"mission", "follow_path", "decide", "load", "goal_reached"} <= set(uids)
    assert watcher.xml == read_btlog(watched.out / "tree.btlog").xml
    assert (uids["follow_path"], 1) in watcher.seen, "seen driving"
    assert watcher.error == b"wrong request header"
    assert watched.report["groot"]["errors"] == 1
    assert watched.report["groot"]["requests"] >= watcher.replies


def test_the_btlog_holds_the_missions_transitions_in_time_order(room):
    watched, _, _ = room
    log = read_btlog(watched.out / "tree.btlog")
    uids = uids_of(log.xml)
    times = [t for t, _, _ in log.transitions]
    assert times == sorted(times) and times[0] == 0
    assert {uid for _, uid, _ in log.transitions} <= set(uids.values())
    events = [json.loads(line) for line in (watched.out / "events.jsonl").read_text().splitlines()]
    start = next(e for e in events if e["event"] == "mission_start")["t"]
    assert abs(log.first_usec - start * 1e6) < 1000, "the first timestamp is the robot clock at the start"
    for decision in watched.report["decisions"]:
        at = decision["stamp"] * 1e6 - log.first_usec
        assert any(uid == uids["decide"] and s == 2 and abs(t - at) < 1000
                   for t, uid, s in log.transitions), "Decide succeeded when the decision was taken"
    end = statuses_at(log, times[-1])
    assert end[uids["mission"]] == 2 and end[uids["goal_reached"]] == 2
    assert abs(times[-1] / 1e6 - watched.report["mission_time"]) < 0.11


@pytest.fixture(scope="module")
def browser():
    if chromium() is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed (.ci/run installs it)")
        pytest.skip("chromium is not installed (apt-get install chromium)")
    page = Chromium()
    yield page
    page.close()


STATE = ("[document.body.dataset.t, document.getElementById('decision').dataset.decision, "
         "Object.fromEntries([...document.querySelectorAll('.node')].map(n => [n.dataset.uid, n.dataset.status]))]")


def _slide(page: Chromium, t: float):
    return page.evaluate(f"(() => {{ const s = document.getElementById('slider'); s.value = {t}; "
                         f"s.dispatchEvent(new Event('input')); return {STATE}; }})()")


def test_tree_html_replays_the_statuses_and_decisions_offline_in_chromium(room, browser):
    watched, _, _ = room
    html = (watched.out / "tree.html").read_text()
    assert not re.search(r"""(src|href)\s*=|url\(|@import|https?://""", html), "nothing to fetch"
    browser.open((watched.out / "tree.html").as_uri())
    requests = [e["params"]["request"]["url"] for e in browser.events
                if e.get("method") == "Network.requestWillBeSent"]
    assert requests and all(u.startswith(("file:", "data:", "about:")) for u in requests), requests
    log = read_btlog(watched.out / "tree.btlog")
    uids = uids_of(log.xml)
    decision = watched.report["decisions"][0]
    at = round(decision["stamp"] - log.first_usec / 1e6, 1)
    end = log.transitions[-1][0] / 1e6
    for t in (0.0, max(0.0, at - 0.5), at, end / 3, 2 * end / 3, end):
        t = round(t, 1)
        shown_t, shown_decision, shown = _slide(browser, t)
        assert float(shown_t) == pytest.approx(t)
        expected = {str(uid): STATUS[s] for uid, s in statuses_at(log, round(t * 1e6)).items()}
        assert shown == expected, f"statuses at t = {t} s"
        assert int(shown_decision) == (0 if t >= at else -1)
    _slide(browser, at)
    panel = browser.evaluate("document.getElementById('decision').textContent")
    assert f"MO {decision['mo']} -> {decision['choice']}" in panel
    assert shown[str(uids["mission"])] == "SUCCESS"
    png = browser.screenshot()
    import matplotlib.image

    image = matplotlib.image.imread(io.BytesIO(png))[..., :3]
    assert image.shape[0] >= 800 and image.shape[1] >= 1200
    colours = {tuple(c) for c in (image[::7, ::7] * 255).astype(int).reshape(-1, 3)}
    assert len(colours) > 30, "not blank"
    running = (abs(image - [1.0, 0xF8 / 255, 0xE1 / 255]).max(axis=2) < 0.02).sum()
    assert running > 1000, "running nodes are drawn in their colour"


def test_tree_html_opens_at_the_time_in_its_fragment_and_plays(room, browser):
    watched, _, _ = room
    browser.open((watched.out / "tree.html").as_uri() + "#t=12.5")
    assert float(browser.evaluate("document.body.dataset.t")) == pytest.approx(12.5)
    browser.evaluate("document.getElementById('play').click()")
    deadline = time.monotonic() + 5.0
    while float(browser.evaluate("document.body.dataset.t")) <= 12.5 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert float(browser.evaluate("document.body.dataset.t")) > 12.5, "play moves the time on"
    browser.evaluate("document.getElementById('play').click()")


def test_tree_html_shows_the_expected_time_and_the_recourse_of_each_option(tmp_path, browser):
    result = run_mission(MissionOptions(scenario="warehouse-ABE", strategy="namounc_expected", seed=0,
                                        out=tmp_path / "expected", quiet=True))
    assert result.exit_code == EXIT_SUCCESS
    decision = result.report["decisions"][0]
    assert decision["strategy"] == "expected"
    assert set(decision["recourse"]) == set(decision["options"])
    browser.open((result.out / "tree.html").as_uri())
    log = read_btlog(result.out / "tree.btlog")
    _slide(browser, round(decision["stamp"] - log.first_usec / 1e6, 1))
    panel = browser.evaluate("document.getElementById('decision').textContent")
    assert "5-95% interval [s]" in panel and "expected [s]" in panel
    assert f"{decision['utilities']['remove:2']:.1f}" in panel
    rows = browser.evaluate("[...document.querySelectorAll('#decision tr.recourse')].map(r => r.textContent)")
    assert len(rows) == len(decision["options"])
    assert any("expected_attempts 1.5" in r and "p_all_fail 0.01" in r for r in rows), rows
    assert any(r.startswith("p_block 0.501") for r in rows), rows
