"""The errors cellcal raises: each names what went wrong and where (file, line, field, device).

Every error here is meant to reach a person as one line; the CLI prints ``str(error)`` and
exits with ``exit_code``.
"""

from __future__ import annotations


class CellcalError(Exception):
    """Base class. ``exit_code`` is the CLI exit status it maps to."""

    exit_code = 1


class DatasetError(CellcalError):
    """A dataset file that cannot be read: names the file, line and field."""

    exit_code = 2

    def __init__(self, path: str, line: int | None, field: str | None, message: str):
        self.path, self.line, self.field = path, line, field
        where = path
        if line is not None:
            where += f", line {line}"
        if field:
            where += f", field '{field}'"
        super().__init__(f"{where}: {message}")


class ConfigError(CellcalError):
    """A configuration file (cell, sensor profile) that is wrong: names the file and field."""

    exit_code = 2

    def __init__(self, path: str, field: str | None, message: str):
        self.path, self.field, self.message = path, field, message
        where = path + (f", field '{field}'" if field else "")
        super().__init__(f"{where}: {message}")


class UsageError(CellcalError):
    """A command-line argument that is wrong: names the option."""

    exit_code = 2


class SolveError(CellcalError):
    """A solve that cannot be carried out (too little data, no valid first guess)."""

    exit_code = 1


class PlanError(CellcalError):
    """A pose plan that cannot be made: says which check failed and how often."""

    exit_code = 2


class DeviceError(CellcalError):
    """A device (robot, sensor) that failed: names the device."""

    exit_code = 2

    def __init__(self, device: str, message: str):
        self.device = device
        super().__init__(f"{device}: {message}")


class DeviceTimeout(DeviceError):
    """No answer in time: names the port or address and the seconds waited."""

    def __init__(self, device: str, seconds: float, what: str = "no reply", then: str = ""):
        self.seconds = seconds
        super().__init__(device, f"{what} within {seconds:.3g} s{then}")


class DeviceErrorReply(DeviceError):
    """The device answered with an error code; ``code`` and ``meaning`` from its profile."""

    def __init__(self, device: str, code: str, meaning: str):
        self.code, self.meaning = code, meaning
        super().__init__(device, f"error reply {code}: {meaning}")


class ConnectionLost(DeviceError):
    """A link that dropped: names the address."""


class RobotFault(DeviceError):
    """The robot is in a state that forbids motion (protective stop, e-stop, not remote...)."""


class Unreachable(DeviceError):
    """The robot refused a target it cannot reach (out of reach, outside the joint limits)
    before moving: a procedure may skip that pose."""


class DeviceCheckError(CellcalError):
    """One or more devices failed their check; nothing moved. Lists every failure."""

    exit_code = 2

    def __init__(self, failures: list[str]):
        self.failures = failures
        super().__init__("device check failed, nothing moved: " + "; ".join(failures))


class Aborted(CellcalError):
    """The user declined or interrupted: nothing further moved."""

    exit_code = 1
