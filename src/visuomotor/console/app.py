r"""The console's web server (Starlette): the page, a state endpoint and one WebSocket per page.

Protocol (``/ws``):

* server → page, **binary**: a camera frame, ``<B view><I ack><I seq>`` + JPEG (:func:`~visuomotor.console.live.frame_message`;
  ``ack`` = the last input sequence number applied before the frame was rendered);
* server → page, **text**: the state as JSON (:meth:`~visuomotor.console.live.LiveCell.state`) about 20 times a
  second;
* page → server, **text** JSON: ``{"type": "key", "key": "ArrowUp", "down": true, "seq": 12}``,
  ``{"type": "gamepad", "axes": [...], "buttons": [...]}``, ``{"type": "clutch", "on": false}``,
  ``{"type": "done"}``, ``{"type": "abort"}``; a malformed message is answered with ``{"error": ...}``.

``GET /`` serves the page, ``GET /state`` the state. The server binds 127.0.0.1 by default.
"""

from __future__ import annotations

import asyncio
import json
from importlib import resources
from typing import Any

from visuomotor.console.live import LiveCell, frame_message


def page_html() -> str:
    return resources.files("visuomotor.console").joinpath("page.html").read_text(encoding="utf-8")


class Hub:
    """A server whose simulation changes (one :class:`LiveCell` per flagged step of a disassembly run);
    ``live`` is ``None`` while nothing needs a person."""

    def __init__(self, live: LiveCell | None = None) -> None:
        import threading

        self.live = live
        self.idle_state: dict[str, Any] = {"flag": None, "plan": [], "views": [], "decision": None}
        self.decision: str | None = None
        self._decided = threading.Event()

    def flag(self, live: LiveCell | None, idle_state: dict[str, Any] | None = None) -> None:
        """Show a new flagged step (with a simulation to drive, or only its description)."""
        self.decision = None
        self._decided.clear()
        if idle_state is not None:
            self.idle_state = {"flag": None, "plan": [], "views": [], "decision": None, **idle_state}
        self.live = live

    def decide(self, kind: str) -> None:
        self.decision = kind
        self.idle_state["decision"] = kind
        self._decided.set()

    def wait_decision(self, timeout: float | None = None) -> str | None:
        self._decided.wait(timeout)
        return self.decision


def make_app(source: LiveCell | Hub) -> Any:
    """The Starlette application serving a :class:`LiveCell`, or the current one of a :class:`Hub`."""
    from starlette.applications import Starlette
    from starlette.responses import HTMLResponse, JSONResponse
    from starlette.routing import Route, WebSocketRoute
    from starlette.websockets import WebSocket, WebSocketDisconnect

    hub = source if isinstance(source, Hub) else Hub(source)

    def current_state() -> dict[str, Any]:
        live = hub.live
        return live.state() if live is not None else {"t": 0.0, **hub.idle_state}

    async def index(request: Any) -> HTMLResponse:
        return HTMLResponse(page_html())

    async def state(request: Any) -> JSONResponse:
        return JSONResponse(current_state())

    async def ws(socket: WebSocket) -> None:
        await socket.accept()

        async def sender() -> None:
            k, shown, sent = 0, None, []
            while True:
                live = hub.live
                if live is not shown:  # a new flagged step: a new simulation, new views
                    shown, sent = live, [0] * (len(live.views) if live is not None else 0)
                    await socket.send_text(json.dumps({"reset": True, **current_state()}))
                if live is not None:
                    for v in range(len(live.views)):
                        if live.frame_seq[v] != sent[v] and live.frames[v] is not None:
                            sent[v] = live.frame_seq[v]
                            await socket.send_bytes(frame_message(v, live.frame_ack[v], sent[v], live.frames[v]))
                if k % 25 == 0:  # the state at 20 Hz, new frames polled every 2 ms
                    await socket.send_text(json.dumps(current_state()))
                k += 1
                await asyncio.sleep(0.002)

        task = asyncio.create_task(sender())
        try:
            while True:
                text = await socket.receive_text()
                live = hub.live
                try:
                    msg = json.loads(text)
                    if isinstance(msg, dict) and msg.get("type") in ("done", "abort"):
                        hub.decide(msg["type"])
                    if live is None:
                        if not (isinstance(msg, dict) and msg.get("type") in ("done", "abort")):
                            raise ValueError("no arm to drive: this step is done by hand (say done or abort)")
                    else:
                        live.handle(msg)
                except (ValueError, TypeError) as exc:
                    await socket.send_text(json.dumps({"error": str(exc)}))
        except WebSocketDisconnect:
            pass
        finally:
            task.cancel()

    return Starlette(routes=[Route("/", index), Route("/state", state), WebSocketRoute("/ws", ws)])


def serve(live: LiveCell | Hub, host: str = "127.0.0.1", port: int = 8765, log_level: str = "warning") -> Any:
    """A uvicorn server for ``live`` (call ``.run()`` to block, or run it in a thread; ``.should_exit = True``
    stops it)."""
    import uvicorn

    if not (0 <= port <= 65535):
        raise ValueError(f"port must be within 0..65535, got {port}")
    return uvicorn.Server(uvicorn.Config(make_app(live), host=host, port=port, log_level=log_level,
                                         ws="websockets-sansio"))
