"""``visuomotor bench console``: the operator console's input-to-frame latency and frame rate on loopback.

The console (live cell + server) runs in this process; a WebSocket client on 127.0.0.1 plays the page: it presses
and releases a key every ``period_s``, each message numbered, and receives the frames. A frame carries the number
of the last input applied before it was rendered, so the latency of an input is the time from sending it to the
first frame of any view that acknowledges it (key → command → simulation → render → frame back). The frame rate
is counted per view over the run (the views are requested at ``fps``, 25 by default: the stream is paced at that
rate, so a request of exactly 20 could never measure more than 20). The client connects once every view has sent
a frame (``first_frames_s``, the start-up, is reported but not measured as latency). Writes ``DIR/results.json`` and
``DIR/report.md``; the targets are ≤ 50 ms latency and ≥ 20 frames/s per view at 640 × 480.
"""

from __future__ import annotations

import asyncio
import json
import socket
import struct
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from visuomotor.io import machine_info, write_json_atomic, write_text_atomic


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


async def _client(port: int, duration_s: float, period_s: float, n_views: int) -> dict[str, Any]:
    import websockets

    sent: dict[int, float] = {}
    lat: list[float] = []
    frames = [0] * n_views
    last_ack, k = 0, 0
    async with websockets.connect(f"ws://127.0.0.1:{port}/ws", max_size=None) as ws:
        t0 = time.perf_counter()
        nxt = t0 + 1.0  # let the stream settle first
        counting_from = nxt
        while time.perf_counter() - t0 < duration_s + 1.0:
            now = time.perf_counter()
            if now >= nxt:
                k += 1
                sent[k] = time.perf_counter()
                await ws.send(json.dumps({"type": "key", "key": "ArrowUp" if k % 4 < 2 else "ArrowDown",
                                          "down": k % 2 == 1, "seq": k}))
                nxt += period_s
            try:
                m = await asyncio.wait_for(ws.recv(), 0.02)
            except asyncio.TimeoutError:
                continue
            if not isinstance(m, bytes):
                continue
            v, ack, _ = struct.unpack("<BII", m[:9])
            if time.perf_counter() >= counting_from:
                frames[v] += 1
            if ack > last_ack:
                t = time.perf_counter()
                for j in range(last_ack + 1, ack + 1):
                    if j in sent:
                        lat.append(1e3 * (t - sent.pop(j)))
                last_ack = ack
        span = time.perf_counter() - counting_from
    return {"latency_ms": lat, "frames": frames, "span_s": span, "inputs": k}


def run_console_bench(out: str | Path, duration_s: float = 10.0, size: tuple[int, int] = (640, 480),
                      fps: float = 25.0, period_s: float = 0.25) -> dict[str, Any]:
    from visuomotor.console.app import serve
    from visuomotor.console.live import LiveCell

    if not (1.0 <= duration_s <= 600.0):
        raise ValueError(f"duration_s must be within 1..600 s, got {duration_s}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    live = LiveCell(task="unbolt", size=size, fps=fps)
    t_start = time.monotonic()
    live.start()
    port = _free_port()
    server = serve(live, port=port)
    th = threading.Thread(target=server.run, daemon=True)
    th.start()
    # measure the running console, not its start: the first simulation steps compile (numba, on a cold cache
    # seconds long, under the scene lock) and the first frames build the GL context; the wait is reported
    while not (server.started and all(live.frame_seq)) and time.monotonic() - t_start < 300 and not live.error:
        time.sleep(0.05)
    first_frames_s = time.monotonic() - t_start
    live.render_ms.clear()  # the render time reported is the measured window's
    try:
        r = asyncio.run(_client(port, duration_s, period_s, len(live.views)))
    finally:
        server.should_exit = True
        th.join(timeout=10)
        live.stop()
    lat = np.array(r["latency_ms"], dtype=float)
    fps_view = [f / r["span_s"] for f in r["frames"]]
    res = {"benchmark": "console", "machine": machine_info(), "size": list(size), "fps_requested": fps,
           "render_workers": live.render_workers, "first_frames_s": first_frames_s,
           "duration_s": r["span_s"], "inputs": r["inputs"], "acknowledged": int(lat.size),
           "latency_ms": {"median": float(np.median(lat)) if lat.size else None,
                          "p95": float(np.percentile(lat, 95)) if lat.size else None,
                          "max": float(lat.max()) if lat.size else None},
           "fps_per_view": dict(zip(live.view_names, fps_view)),
           "render_ms_mean": float(np.mean(live.render_ms)) if live.render_ms else None}
    res["targets"] = [
        {"target": "key press → command → simulation → frame back ≤ 50 ms on loopback (p95)",
         "value": res["latency_ms"]["p95"], "passed": None if not lat.size else res["latency_ms"]["p95"] <= 50.0},
        {"target": f"≥ 20 frames/s per view at {size[0]}×{size[1]}", "value": min(fps_view) if fps_view else None,
         "passed": None if not fps_view else min(fps_view) >= 20.0},
    ]
    write_json_atomic(out / "results.json", res)
    lines = ["# Operator console: latency and frame rate", "",
             f"{size[0]}×{size[1]}, {len(live.views)} views requested at {fps:g} frames/s each, "
             f"{res['inputs']} key events over {r['span_s']:.1f} s on 127.0.0.1; rendering is MuJoCo's offscreen "
             f"renderer in {live.render_workers} worker thread(s) (here {res['render_ms_mean'] or float('nan'):.1f} "
             f"ms per frame incl. JPEG). Measured once every view had sent a frame, {first_frames_s:.1f} s after "
             "the start.", "",
             "| target | measured | verdict |", "|---|---|---|"]
    for t in res["targets"]:
        v = "—" if t["value"] is None else f"{t['value']:.1f}"
        lines.append(f"| {t['target']} | {v} | {'n/a' if t['passed'] is None else 'PASS' if t['passed'] else 'MISS'} |")
    lines += ["", "Latency (ms): median {median}, p95 {p95}, max {max}".format(
        **{k: "—" if v is None else f"{v:.1f}" for k, v in res["latency_ms"].items()}),
        "", "Frames/s per view: " + ", ".join(f"{k} {v:.1f}" for k, v in res["fps_per_view"].items())]
    write_text_atomic(out / "report.md", "\n".join(lines) + "\n")
    return res
