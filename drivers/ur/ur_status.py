"""Pure helpers of the UR driver: safety words from status bits, model and version strings,
and the meaning of ur_rtde's error texts.

Bits of ``safety_status_bits`` (RTDE): 0 normal, 1 reduced, 2 protective stopped, 3 recovery,
4 safeguard stopped, 5 system e-stopped, 6 robot e-stopped, 7 e-stopped, 8 violation, 9 fault,
10 stopped due to safety. ``runtime_state``: 0 stopping, 1 stopped, 2 playing, 3 pausing,
4 paused, 5 resuming.
"""

from __future__ import annotations

import re

RUNTIME_PLAYING = 2
RUNTIME_WORDS = {0: "stopping", 1: "stopped", 2: "playing", 3: "pausing", 4: "paused",
                 5: "resuming"}

#: safety words that forbid motion, with what a person should do about them
SAFETY_ADVICE = {
    "protective_stop": "protective stop: find the cause, then unlock it on the pendant",
    "emergency_stop": "emergency stop: release the e-stop button and restart on the pendant",
    "safeguard_stop": "safeguard stop: a safety input (door, light curtain) is open",
    "violation": "safety violation: restart safety on the pendant",
    "fault": "safety fault: see the pendant's log",
    "recovery": "recovery mode: jog the arm back inside its limits on the pendant",
}


def safety_word(bits: int) -> str:
    """One word for the safety state: ``normal``, ``reduced``, ``protective_stop``, ..."""
    if bits & ((1 << 5) | (1 << 6) | (1 << 7)):
        return "emergency_stop"
    if bits & (1 << 2):
        return "protective_stop"
    if bits & (1 << 4):
        return "safeguard_stop"
    if bits & (1 << 8):
        return "violation"
    if bits & (1 << 9):
        return "fault"
    if bits & (1 << 3):
        return "recovery"
    if bits & (1 << 1):
        return "reduced"
    return "normal"


def dashboard_safety_word(reply: str) -> str:
    """``Safetystatus: PROTECTIVE_STOP`` -> ``protective_stop`` (the same words as above)."""
    value = reply.split(":", 1)[-1].strip().upper()
    if "EMERGENCY" in value:
        return "emergency_stop"
    return {"NORMAL": "normal", "REDUCED": "reduced", "PROTECTIVE_STOP": "protective_stop",
            "SAFEGUARD_STOP": "safeguard_stop", "VIOLATION": "violation", "FAULT": "fault",
            "RECOVERY": "recovery"}.get(value, value.lower() or "unknown")


def parse_version(reply: str) -> tuple[int, int, int, int] | None:
    """``URSoftware 5.11.1.108318 (Mar 22 2021)`` -> (5, 11, 1, 108318)."""
    m = re.search(r"(\d+)\.(\d+)\.(\d+)(?:\.(\d+))?", reply)
    if not m:
        return None
    return tuple(int(x or 0) for x in m.groups())  # type: ignore[return-value]


def model_name(dashboard_model: str, major_version: int) -> str:
    """``get robot model`` says ``UR5`` on an e-Series too; PolyScope 5 means e-Series."""
    m = dashboard_model.strip().upper()
    if major_version >= 5 and m in ("UR3", "UR5", "UR10", "UR16"):
        return m + "e"
    return m


def classify_connect_error(text: str) -> str:
    """What a ur_rtde constructor's RuntimeError means: ``remote``, ``program``, ``unreachable``
    or ``other``."""
    low = text.lower()
    if "remote control" in low:
        return "remote"
    if "control script" in low or "program" in low:
        return "program"
    if "could not connect" in low or "timeout connecting" in low or "connection refused" in low:
        return "unreachable"
    return "other"
