"""The operator console: its HTTP/WebSocket protocol (in-process client) and the page in a real browser
(headless Chromium driven by Playwright) — a key press moves the simulated arm."""

from __future__ import annotations

import json
import shutil
import socket
import struct
import threading
import time

import numpy as np
import pytest

from visuomotor.console.app import make_app, serve
from visuomotor.console.live import LiveCell
from visuomotor.teleop.devices import DeviceError


@pytest.fixture(scope="module")
def live():
    lc = LiveCell(task="unbolt", size=(320, 240), fps=10).start()
    yield lc
    lc.stop()


def _wait(cond, timeout=20.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if cond():
            return True
        time.sleep(0.05)
    return False


def test_http_and_websocket_protocol(live) -> None:
    from starlette.testclient import TestClient

    client = TestClient(make_app(live))
    page = client.get("/")
    assert page.status_code == 200 and "operator console" in page.text and "/ws" in page.text
    st = client.get("/state").json()
    assert st["arm"] == "ur_wrench" and st["target"] == live.target and len(st["views"]) == 3
    assert st["flag"]["level"] in ("M", "S-At", "At")
    assert _wait(lambda: all(s > 0 for s in live.frame_seq))
    with client.websocket_connect("/ws") as ws:
        got_frame = got_state = False
        for _ in range(200):
            m = ws.receive()
            if m.get("bytes"):
                view, ack, seq = struct.unpack("<BII", m["bytes"][:9])
                assert 0 <= view < 3 and seq >= 1 and m["bytes"][9:11] == b"\xff\xd8"  # a JPEG
                got_frame = True
            elif m.get("text"):
                s = json.loads(m["text"])
                assert "tcp_m" in s and "wrench" in s
                got_state = True
            if got_frame and got_state:
                break
        assert got_frame and got_state
        ws.send_text(json.dumps({"type": "key", "key": "w", "down": True, "seq": 7}))
        assert _wait(lambda: live.input_seq >= 7 and "w" in live.device.keyboard.held)
        ws.send_text(json.dumps({"type": "key", "key": "w", "down": False, "seq": 8}))
        ws.send_text(json.dumps({"type": "teleport"}))
        for _ in range(200):
            m = ws.receive()
            if m.get("text") and "error" in json.loads(m["text"]) and "t" not in json.loads(m["text"]):
                assert "unknown console message type" in json.loads(m["text"])["error"]
                break
        else:
            pytest.fail("no error reply to a bad message")
        ws.send_text(json.dumps({"type": "clutch", "on": False}))
        assert _wait(lambda: live.device.clutch is False)
        ws.send_text(json.dumps({"type": "clutch", "on": True}))
    with pytest.raises(DeviceError, match="unmapped key"):
        live.handle({"type": "key", "key": "F13", "down": True})


def test_done_resolves_the_flagged_step() -> None:
    lc = LiveCell(task="unbolt", size=(160, 120), fps=5)
    lc.handle({"type": "done"})
    assert lc.wait_decision(0.1) == "done"
    with pytest.raises(ValueError, match="fps"):
        LiveCell(task="unbolt", fps=500)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_browser_shows_the_flagged_step_and_keys_move_the_arm(live) -> None:
    """Headless Chromium (Debian's ``chromium``, installed by ``.ci/run``) loads the page over HTTP + WebSocket;
    the page shows the flagged step and the camera frames; holding ArrowUp moves the simulated TCP along +x."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    assert chromium, "the browser test needs Debian's chromium (apt-get install -y chromium; .ci/run does it)"
    from playwright.sync_api import sync_playwright

    port = _free_port()
    server = serve(live, port=port)
    th = threading.Thread(target=server.run, daemon=True)
    th.start()
    assert _wait(lambda: server.started, 15)
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"], headless=True)
            page = browser.new_page()
            page.goto(f"http://127.0.0.1:{port}/")
            page.wait_for_selector("#flagname", timeout=20000)
            assert live.target in page.inner_text("#flag")
            page.wait_for_function("window.consoleStats.frames > 2", timeout=20000)
            x0 = np.array(live.state()["tcp_m"])
            # held until the TCP has moved 1 cm (the simulation runs at most in real time, slower on a loaded
            # machine, so a fixed hold time would move it by an amount that depends on the load)
            page.keyboard.down("ArrowUp")
            moved_1cm = _wait(lambda: np.array(live.state()["tcp_m"])[0] - x0[0] > 0.01, 30)
            page.keyboard.up("ArrowUp")
            assert moved_1cm, live.state()["tcp_m"]
            moved = np.array(live.state()["tcp_m"]) - x0
            assert abs(moved[1]) < 0.3 * moved[0] and abs(moved[2]) < 0.3 * moved[0]
            # the page reports the new TCP too (the state stream)
            page.wait_for_function(f"JSON.parse(document.getElementById('tcp').dataset.tcp)[0] > {x0[0] + 0.005}",
                                   timeout=10000)
            page.click("#done")
            assert live.wait_decision(10) == "done"
            browser.close()
    finally:
        server.should_exit = True
        th.join(timeout=10)


def test_console_operator_flags_steps_of_a_disassembly_run(tmp_path) -> None:
    """`disassemble --operator console`: each handed-over step appears flagged on the console (a live cell for a
    step an arm's tool can do); 'done' from the page lets the run go on to completion."""
    import asyncio

    import websockets

    from visuomotor.console.operator import ConsoleOperator
    from visuomotor.planning.run import DisassembleConfig, disassemble
    from test_planning import Scripted

    port = _free_port()
    op = ConsoleOperator(port=port, fps=2, size=(160, 120), timeout_s=60)
    seen: list[dict] = []

    def person() -> None:
        async def run() -> None:
            assert _wait(lambda: op.server is not None and op.server.started, 30)
            async with websockets.connect(f"ws://127.0.0.1:{port}/ws", max_size=None) as ws:
                last = None
                while True:
                    try:
                        m = await asyncio.wait_for(ws.recv(), 30)
                    except (asyncio.TimeoutError, websockets.ConnectionClosed):
                        return
                    if isinstance(m, bytes):
                        continue
                    s = json.loads(m)
                    f = s.get("flag")
                    if f and f["task"] != last and s.get("decision") is None:
                        last = f["task"]
                        seen.append({"flag": f, "arm": s.get("arm"), "plan": len(s.get("plan", []))})
                        await ws.send(json.dumps({"type": "done"}))

        asyncio.run(run())

    th = threading.Thread(target=person, daemon=True)
    th.start()
    fake = Scripted({"stack_lh.end_plate.b01": ["engagement_failed", "engagement_failed"]})
    s = disassemble(DisassembleConfig(pack="mini_stack", operator="console"), tmp_path, runner=fake, report=False,
                    operator=op)
    op.close()
    assert s["completed"] and s["steps_done"] == s["steps_total"]
    assert seen and all(x["plan"] == s["steps_total"] for x in seen)
    bolt = [x for x in seen if x["flag"]["task"].endswith("stack_lh.end_plate.b01")]
    assert bolt and bolt[0]["arm"] is not None  # a live cell with the wrench arm to drive
    assert bolt[0]["flag"]["reason"].endswith("engagement_failed")
    assert any(x["flag"]["level"] == "M" and x["arm"] is None for x in seen)  # a manual step: description only


def test_console_bench_round_trip(tmp_path) -> None:
    from visuomotor.cli import main

    assert main(["bench", "console", "--duration", "2", "--size", "160x120", "--fps", "5",
                 "--out", str(tmp_path)]) == 0
    res = json.loads((tmp_path / "results.json").read_text())
    assert res["inputs"] >= 4 and res["acknowledged"] >= 1 and len(res["fps_per_view"]) == 3
    assert res["render_workers"] == 2 and res["first_frames_s"] > 0  # measured after every view sent a frame
    assert all(v > 0 for v in res["fps_per_view"].values()) and (tmp_path / "report.md").is_file()
    assert main(["bench", "console", "--duration", "0.1", "--out", str(tmp_path)]) == 2


def test_render_workers_share_the_frame_slots(live) -> None:
    """Two render workers take the frame slots in turn: every view keeps getting new frames, each view's frames
    are in slot order (a late frame never replaces a newer one), and a bad worker count is refused."""
    assert live.render_workers == 2 and len(live._render_threads) == 2
    assert all(th.is_alive() for th in live._render_threads)
    seq0 = list(live.frame_seq)
    assert _wait(lambda: all(s > s0 + 2 for s, s0 in zip(live.frame_seq, seq0)))
    shown = list(live._slot_shown)
    assert all(k % len(live.views) == v for v, k in enumerate(shown))  # slot k renders view k mod n
    with pytest.raises(ValueError, match="render_workers must be within 1..8, got 0"):
        LiveCell(task="unbolt", render_workers=0)
