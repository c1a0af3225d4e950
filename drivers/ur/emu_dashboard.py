"""The emulator's dashboard server (port 29999): line commands, one reply line each.

The replies follow PolyScope 5's dashboard server. Besides, the emulator's own control channel
lives here, under the prefix ``emulator`` (a real controller answers "could not understand"):

* ``emulator truth`` -> one JSON line (``Controller.truth()``: joints, reported and true
  flange pose, TCP, safety, runtime state, recent events);
* ``emulator fault KIND [at=F] [down=S]`` -> ``ok`` (``at=now`` fires at once; see
  ``emu_controller`` for the kinds);
* ``emulator clear`` -> ``ok``: faults disarmed, stops released, remote control back.
"""

from __future__ import annotations

import json
import socket

from .emu_controller import DASHBOARD_SAFETY, PLAYING, Controller

GREETING = "Connected: Universal Robots Dashboard Server"


def _model_family(model: str) -> str:
    """``get robot model`` answers the family without the e-Series suffix (UR5e -> UR5)."""
    return model[:-1] if model.endswith("e") else model


class DashboardServer:
    def __init__(self, ctl: Controller) -> None:
        self.ctl = ctl

    def handler(self, sock: socket.socket) -> None:
        f = sock.makefile("rb")
        sock.sendall((GREETING + "\n").encode())
        for raw in f:
            line = raw.decode("utf-8", errors="replace").strip()
            if not line:
                continue
            reply = self.reply(line)
            sock.sendall((reply + "\n").encode())
            if line == "quit":
                return

    def reply(self, line: str) -> str:
        ctl = self.ctl
        low = line.lower()
        if low.startswith("emulator"):
            return self._emulator(line.split()[1:])
        with ctl.lock:
            running = ctl.runtime_state == PLAYING
            v = ".".join(str(x) for x in ctl.version)
            if low == "polyscopeversion":
                return f"URSoftware {v} (Mar 22 2021)"
            if low == "get serial number":
                return ctl.serial
            if low == "get robot model":
                return _model_family(ctl.model)
            if low == "is in remote control":
                return "true" if ctl.remote else "false"
            if low == "robotmode":
                return "Robotmode: " + ("RUNNING" if ctl.safety != "emergency_stop" else "IDLE")
            if low in ("safetystatus", "safetymode"):
                word = "Safetystatus" if low == "safetystatus" else "Safetymode"
                return f"{word}: {DASHBOARD_SAFETY[ctl.safety]}"
            if low == "programstate":
                state = {PLAYING: "PLAYING", 4: "PAUSED"}.get(ctl.runtime_state, "STOPPED")
                return f"{state} {ctl.program_name}"
            if low == "running":
                return f"Program running: {'true' if running else 'false'}"
            if low == "stop":
                if not ctl.remote:
                    return "Failed to execute: stop"
                ctl.stop_program("dashboard stop")
                return "Stopped"
            if low == "pause":
                return "Failed to execute: pause"
            if low == "play":
                return "Failed to execute: play"
            if low == "unlock protective stop":
                if ctl.unlock_protective_stop():
                    return "Protective stop releasing"
                return "Cannot unlock protective stop until 5s after occurrence. Always inspect cause of protective stop before unlocking"
            if low == "close safety popup":
                return "closing safety popup"
            if low == "close popup":
                return "closing popup"
            if low == "power on":
                return "Powering on"
            if low == "brake release":
                return "Brake releasing"
            if low == "get loaded program":
                return f"Loaded program: {ctl.program_name}"
            if low == "quit":
                return "Disconnected"
        return f"could not understand: '{line}'"

    def _emulator(self, words: list[str]) -> str:
        ctl = self.ctl
        if not words:
            return "emulator: truth | fault KIND [at=F|now] [down=S] | clear"
        if words[0] == "truth":
            return json.dumps(ctl.truth())
        if words[0] == "clear":
            ctl.clear_faults()
            return "ok"
        if words[0] == "fault" and len(words) >= 2:
            at: float | None = 0.5
            down: float | None = None
            try:
                for opt in words[2:]:
                    key, _, val = opt.partition("=")
                    if key == "at":
                        at = None if val == "now" else float(val)
                    elif key == "down":
                        down = float(val)
                    else:
                        return f"error: unknown option '{opt}'"
                ctl.arm_fault(words[1], at=at, down_s=down)
            except ValueError as e:
                return f"error: {e}"
            return "ok"
        return f"error: unknown emulator command '{' '.join(words)}'"
