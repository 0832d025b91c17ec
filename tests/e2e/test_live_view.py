"""End to end in a real browser: Debian's headless Chromium opens the live
view (`/` of `i2x-rsu replay --http`) while the replay runs at the board's
period, and the test reads back (over the DevTools protocol) which cycle the
page says it drew and what it drew for each agent. Those must be the
predictions the RSU broadcast in that cycle: the payload capture, decoded by
i2x-inspect, holds the same agents with the same mode probabilities and
end points (within the payload's quantisation). A screenshot of the page
(PNG) is saved; with I2X_LIVE_VIEW_PNG=path it is also written there (the
README's picture, runtime/app/web/live_view.png).
"""
import base64
import json
import os
import subprocess
import time

import pytest

from chromium_cdp import CHROMIUM, Browser
from test_http import DEMO, Rsu

INSPECT = os.environ["I2X_INSPECT"]

# The payload's points are 0.1 m steps; probabilities a byte.
POINT_TOLERANCE_M = 0.051 + 0.001
PROBABILITY_TOLERANCE = 1.0 / 255 + 0.001


# What the page says it drew, read in one go (the page cannot redraw meanwhile).
READBACK = """JSON.stringify({
  cycle: document.body.dataset.cycle,
  scene: Number(document.body.dataset.scene),
  lanes: Number(document.body.dataset.lanes),
  agents: document.body.dataset.agents,
  drawn: [...document.querySelectorAll('#drawn li')].map(li => ({
    id: Number(li.dataset.id), x: Number(li.dataset.x), y: Number(li.dataset.y),
    modes: li.dataset.modes.split(' ').map(m => m.split(':').map(Number))}))})"""


def read_page(browser, min_cycle, timeout=30):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        shown = json.loads(browser.evaluate(READBACK) or "{}")
        if shown.get("cycle") and int(shown["cycle"]) >= min_cycle:
            return shown
        time.sleep(0.05)
    raise AssertionError("the page drew no cycle")


def broadcast(capture):
    """{cycle: {track_id: agent}} from the payload capture."""
    lines = subprocess.run([INSPECT, "payload", str(capture)], capture_output=True, text=True,
                           check=True).stdout.splitlines()
    cycles = {}
    records = [json.loads(line) for line in lines]
    assert records[-1]["summary"]["rejected"] == 0, records[-1]
    for record in records[:-1]:
        assert record["status"] == "accepted"
        for agent in record["agents"]:
            cycles.setdefault(record["cycle"], {})[agent["track_id"]] = agent
    return cycles


def check_drawn_is_broadcast(shown, cycles):
    cycle = int(shown["cycle"])
    sent = cycles[cycle]
    drawn = {a["id"]: a for a in shown["drawn"]}
    assert shown["agents"] == ",".join(str(a["id"]) for a in shown["drawn"])
    assert set(drawn) == set(sent), (cycle, sorted(drawn), sorted(sent))
    for track_id, agent in sent.items():
        page = drawn[track_id]
        assert abs(page["x"] - agent["x"]) <= POINT_TOLERANCE_M
        assert abs(page["y"] - agent["y"]) <= POINT_TOLERANCE_M
        page_modes = {int(k): (p, x, y) for k, p, x, y in page["modes"]}
        sent_modes = {mode["scene"]: mode for mode in agent["modes"]}
        if shown["scene"] == -1:  # every mode sent is drawn
            assert set(sent_modes) <= set(page_modes), (track_id, page_modes, sent_modes)
        for k in set(sent_modes) & set(page_modes):
            p, x, y = page_modes[k]
            mode = sent_modes[k]
            assert abs(p - mode["probability"]) <= PROBABILITY_TOLERANCE, (track_id, mode, p)
            end = mode["points"][-1]
            assert abs(x - end[0]) <= POINT_TOLERANCE_M, (track_id, mode["scene"], x, end)
            assert abs(y - end[1]) <= POINT_TOLERANCE_M, (track_id, mode["scene"], y, end)
    return cycle


@pytest.mark.skipif(CHROMIUM is None, reason="needs Debian's chromium (scripts/install-deps.sh)")
def test_page_draws_the_cycle_it_says(tmp_path):
    capture = tmp_path / "payloads.cap"
    cycles_run = 60
    # The browser first: it takes seconds to start on a loaded host.
    browser = Browser(tmp_path / "chromium")
    rsu = None
    try:
        rsu = Rsu(["replay", "--recording", DEMO, "--realtime", "--max-cycles", str(cycles_run),
                       "--capture", str(capture), "--http-hold",
                   # Every cycle runs the model however loaded the host: the
                   # page must show K modes, not the one-mode fallback.
                   "--deadline-ms", "2000"], tmp_path)
        browser.call("Page.enable")
        browser.call("Page.navigate", url=rsu.base + "/")
        # Midway through the replay: whichever cycle the page shows.
        during = read_page(browser, min_cycle=1)
        rsu.wait_finished()
        # The replay holds its last cycle: the page catches up and stays there.
        final = read_page(browser, min_cycle=cycles_run - 1)
        png = base64.b64decode(browser.call("Page.captureScreenshot", format="png")["data"])
        after = json.loads(browser.evaluate(READBACK))
        # Joint scene 2 alone: every agent's mode 2, nothing else.
        browser.evaluate("document.querySelector('#scenes input[value=\"2\"]').click()")
        scene2 = json.loads(browser.evaluate(READBACK))
    finally:
        browser.close()
        code = rsu.stop()[0] if rsu else None
    assert code == 0
    cycles = broadcast(capture)
    assert len(cycles) == cycles_run
    mid = check_drawn_is_broadcast(during, cycles)
    assert mid < cycles_run - 1, "the page was read only after the run"
    assert check_drawn_is_broadcast(final, cycles) == cycles_run - 1
    assert after["cycle"] == final["cycle"]  # the screenshot shows that cycle
    map_lanes = len(json.load(open(os.path.join(DEMO, "map.json")))["LANE"])
    assert final["lanes"] == map_lanes
    # The model's K = 6 modes of every agent, then the one joint scene chosen.
    assert final["scene"] == -1
    assert all([m[0] for m in a["modes"]] == list(range(6)) for a in final["drawn"]), final
    assert scene2["scene"] == 2 and scene2["cycle"] == final["cycle"]
    assert all([m[0] for m in a["modes"]] == [2] for a in scene2["drawn"]), scene2
    assert check_drawn_is_broadcast(scene2, cycles) == cycles_run - 1
    assert png.startswith(b"\x89PNG") and len(png) > 20_000
    (tmp_path / "live_view.png").write_bytes(png)
    if os.environ.get("I2X_LIVE_VIEW_PNG"):
        with open(os.environ["I2X_LIVE_VIEW_PNG"], "wb") as f:
            f.write(png)
