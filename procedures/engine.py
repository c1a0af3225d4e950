"""The procedure engine: owns a run. It carries out the steps a procedure yields against a
robot and a sensor, and nothing else touches a device during a procedure.

* Steps are dispatched through ``Engine.handlers`` (step type -> method).
* A ``DeviceError`` raised by a step is thrown into the procedure at its ``yield``, so the
  procedure can skip a pose or end cleanly; what it does not catch ends the run.
* Safety: in a ``finally`` the engine stops every device a step commanded (the robot after a
  ``Move`` or ``SetTcp``, a sensor that has a ``stop``), on any error and on Ctrl-C / SIGTERM
  (``KeyboardInterrupt``); a stop is logged, never raised, and a signal that arrives while
  the devices are being stopped ends the run once they are (nothing after it runs).
* Every ``Record`` is appended to the dataset at once (``DatasetWriter``: flushed and fsynced),
  so a run that dies keeps every pose it finished.
* Progress is an observer (``Observer``) the caller attaches; the engine only tells it which
  step ran and what came back.

Units: metres, radians, seconds. Poses are ``Pose`` (``T_base_flange``).
"""

from __future__ import annotations

import logging
import time
from datetime import datetime, timezone
from typing import Any, Callable, Generator, Iterable, Optional, Protocol

import numpy as np

from cellcal import safety as sf
from cellcal.dataset import DatasetWriter, Sample
from cellcal.drivers.sensors.averaging import average_reads
from cellcal.errors import (CellcalError, DeviceCheckError, DeviceError, DeviceTimeout, PlanError,
                            RobotFault)
from cellcal.protocols import Robot, RobotInfo, RobotState, Sensor
from cellcal.procedures.steps import (AskController, CheckDevices, Measure, Measurement, Move,
                                      Prompt, Record, SetTcp, Settle)

log = logging.getLogger("cellcal.procedures.engine")

PromptFn = Callable[[Prompt], bool]
STOP_TRIES = 3            # a stop cut short by Ctrl-C / SIGTERM is tried again this often


class Observer(Protocol):
    """Told about every step the engine carried out (``result`` is what went back)."""

    def step_done(self, step: Any, result: Any) -> None: ...

    def close(self) -> None: ...


def now_iso() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


class Engine:
    """Runs procedures (generators of steps) on ``robot`` and ``sensor``.

    ``writer`` receives every ``Record``; ``prompt`` answers ``Prompt`` steps (the UI's
    ``answer``; without one every prompt is answered no); ``speed_m_s``/``accel_m_s2`` and the
    joint pair cap every move (from the cell's limits).
    """

    def __init__(self, robot: Robot, sensor: Optional[Sensor], writer: Optional[DatasetWriter],
                 *, speed_m_s: float, accel_m_s2: float, joint_speed_rad_s: float,
                 joint_accel_rad_s2: float, prompt: Optional[PromptFn] = None,
                 settle_packets: int = 3):
        self.robot, self.sensor, self.writer = robot, sensor, writer
        self.speed_m_s, self.accel_m_s2 = speed_m_s, accel_m_s2
        self.joint_speed_rad_s, self.joint_accel_rad_s2 = joint_speed_rad_s, joint_accel_rad_s2
        self.prompt = prompt or (lambda p: False)
        self.settle_packets = settle_packets
        self._last: Optional[Measurement] = None
        self._commanded: list = []
        self.handlers: dict[type, Callable[[Any], Any]] = {
            CheckDevices: self._check_devices, Move: self._move, Settle: self._settle,
            Measure: self._measure, Prompt: self._prompt, Record: self._record,
            SetTcp: self._set_tcp, AskController: self._ask_controller}

    # the run loop ---------------------------------------------------------------------------
    def run(self, procedure: Generator, observers: Iterable[Observer] = ()) -> Any:
        """Carry out ``procedure``; returns its return value."""
        observers = list(observers)
        self._commanded = []
        in_flight: Optional[BaseException] = None
        try:
            result: Any = None
            error: Optional[BaseException] = None
            while True:
                try:
                    step = procedure.throw(error) if error is not None else \
                        procedure.send(result)
                except StopIteration as stop:
                    return stop.value
                error, result = None, None
                handler = self.handlers.get(type(step))
                if handler is None:
                    raise TypeError(f"the engine does not know the step {step!r}")
                try:
                    result = handler(step)
                except DeviceError as e:
                    log.info("step %s failed: %s", type(step).__name__, e)
                    error = e
                    continue
                for o in observers:
                    o.step_done(step, result)
        except BaseException as e:
            in_flight = e
            raise
        finally:
            interrupt = self._stop_commanded()          # the devices first: nothing delays it
            try:
                procedure.close()
            except KeyboardInterrupt as e:
                interrupt = interrupt or e
            for o in observers:
                try:
                    o.close()
                except Exception as e:  # noqa: BLE001 - progress must not mask the outcome
                    log.error("progress observer failed: %s", e)
            if interrupt is not None and in_flight is None:
                # Ctrl-C or SIGTERM while the devices were being stopped at the end: they are
                # stopped now, and the run ends as the signal asked (nothing after it runs)
                raise interrupt

    def _touch(self, device) -> None:
        if device is not None and all(device is not d for d in self._commanded):
            self._commanded.append(device)

    def _stop_commanded(self) -> Optional[KeyboardInterrupt]:
        """Stop every device a step commanded; logs failures, never raises. A Ctrl-C or SIGTERM
        (``KeyboardInterrupt``) that cuts a stop short is held: that stop is tried again (up to
        ``STOP_TRIES`` times), the others go on, and the first such signal is returned for the
        caller to raise once every device is stopped."""
        interrupt: Optional[KeyboardInterrupt] = None
        for dev in self._commanded:
            stop = getattr(dev, "stop", None)
            if stop is None:
                continue
            name = getattr(dev, "name", "device")
            for _ in range(STOP_TRIES):
                try:
                    stop()
                    log.info("%s stopped", name)
                    break
                except KeyboardInterrupt as e:
                    interrupt = interrupt or e
                    log.info("stopping %s was interrupted by a signal: stopping it again", name)
                except BaseException as e:  # noqa: BLE001 - a stop must never raise
                    log.error("could not stop %s: %s", name, e)
                    break
            else:
                log.error("could not stop %s: every try was interrupted by a signal", name)
        self._commanded = []
        return interrupt

    def _name(self) -> str:
        return getattr(self.robot, "name", "robot")

    def _robot_moved(self) -> bool:
        return any(d is self.robot for d in self._commanded)

    # steps ----------------------------------------------------------------------------------
    def _check_devices(self, step: CheckDevices) -> RobotInfo:
        """Connect to every device and read it once; ``DeviceCheckError`` lists every device
        that failed (robot unreachable or not ready for motion, sensor silent)."""
        failures: list[str] = []
        info: Optional[RobotInfo] = None
        rname = self._name()
        try:
            info = self.robot.connect()          # the UR: read-only (nothing uploaded)
            rname = self._name()
            check = getattr(self.robot, "check_before_motion", None)
            if callable(check):                   # model, safety (strict), remote, held program
                problems, q = check()
                failures += [f"robot {rname}: {p}" for p in problems]
            else:
                state = self.robot.read_state()
                try:
                    self._check_safety(state)
                except RobotFault as e:
                    failures.append(f"robot {e}")
                q = state.q
            q = np.asarray(q, dtype=float)
            if q.size != 6 or not np.all(np.isfinite(q)):
                failures.append(f"robot {rname}: no valid joint positions")
        except CellcalError as e:
            failures.append(f"robot {e}" if rname in str(e) else f"robot {rname}: {e}")
        except OSError as e:
            failures.append(f"robot {rname}: {e}")
        sname = getattr(self.sensor, "name", "sensor")
        if self.sensor is not None:
            try:
                self.sensor.connect()
                pts = np.asarray(self.sensor.read_points(step.timeout_s), dtype=float)
                if pts.size and not np.all(np.isfinite(pts)):
                    failures.append(f"sensor {sname}: returned non-finite points")
            except CellcalError as e:
                failures.append(f"sensor {e}" if sname in str(e) else f"sensor {sname}: {e}")
            except OSError as e:
                failures.append(f"sensor {sname}: {e}")
        if failures:
            raise DeviceCheckError(failures)
        assert info is not None
        return info

    def _check_safety(self, state: RobotState) -> None:
        # one decision for every driver (cellcal.safety); reduced mode: refused before the
        # first move unless the cell allows it (the robot carries the cell's flag), never after
        allow = bool(getattr(self.robot, "allow_reduced", False))
        ok, why = sf.motion_allowed(state.safety, allow_reduced=allow, started=self._robot_moved())
        if not ok:
            raise RobotFault(self._name(),
                             f"safety state is {state.safety}: {why}; clear it on the pendant, "
                             "then resume with --resume")

    def _move(self, step: Move) -> RobotState:
        self._touch(self.robot)
        if step.q is not None:
            speed = self.joint_speed_rad_s if step.joint_speed_rad_s is None else \
                min(self.joint_speed_rad_s, step.joint_speed_rad_s)
            state = self.robot.move_j(np.asarray(step.q, dtype=float), speed,
                                      self.joint_accel_rad_s2)
        else:
            state = self.robot.move_l(step.T_base_flange, self.speed_m_s, self.accel_m_s2)
        self._check_safety(state)
        return state

    def _settle(self, step: Settle) -> RobotState:
        # a driver that settles on its own (the UR: settle time, pose averaged over the
        # acquisition window, re-measured while it rings) is asked; otherwise the state is
        # polled until still for settle_packets reads
        steady = getattr(self.robot, "steady_state", None)
        if callable(steady):
            state = steady(timeout_s=step.timeout_s)
            self._check_safety(state)
            if step.dwell_s > 0:
                time.sleep(step.dwell_s)
            return state
        deadline = time.monotonic() + step.timeout_s
        still = 0
        while True:
            state = self.robot.read_state()
            self._check_safety(state)
            still = still + 1 if state.speed <= step.speed_rad_s else 0
            if still >= self.settle_packets:
                break
            if time.monotonic() > deadline:
                raise DeviceTimeout(self._name(), step.timeout_s, "did not come to rest")
            time.sleep(0.002)
        if step.dwell_s > 0:
            time.sleep(step.dwell_s)
        return state

    def _measure(self, step: Measure) -> Measurement:
        if self.sensor is None:
            raise TypeError("a Measure step needs a sensor")
        state = self.robot.read_state()
        self._check_safety(state)
        if hasattr(self.sensor, "stop"):
            self._touch(self.sensor)
        reads = [np.asarray(self.sensor.read_points(step.timeout_s), dtype=float).reshape(-1, 3)
                 for _ in range(max(1, step.averaging))]
        if len(reads) > 1:
            avg = average_reads(reads, self.sensor.kind)
            points, spread, extra = avg.points, avg.spread_m, avg.to_extra()
        else:
            points, spread, extra = reads[0], None, {}
            last = getattr(self.sensor, "last", None)   # a sensor that averages on its own
            if hasattr(last, "to_extra"):
                extra = dict(last.to_extra())
                spread = extra.get("spread_m")
        self._last = Measurement(points, state, spread, len(reads), extra)
        return self._last

    def _prompt(self, step: Prompt) -> bool:
        return bool(self.prompt(step))

    def _record(self, step: Record) -> Sample:
        m = self._last
        if m is None:
            raise TypeError("a Record step needs a Measure before it")
        sample = Sample(flange=m.state.T_base_flange, points=m.points,
                        q=_q6(m.state.q), t=now_iso(), id=step.pose_id, extra=dict(m.extra))
        spread = getattr(self.robot, "last_pose_spread_m", None)   # a UR's averaged flange pose
        if spread is not None:
            sample.extra["flange_spread_m"] = float(spread)
        if self.writer is not None:
            self.writer.append(sample)
        self._last = None
        return sample

    def _ask_controller(self, step: AskController) -> list[str]:
        """The controller's own check of the run's poses; a pose it refuses ends the run
        before anything moved (``PlanError``). Robots that cannot be asked pass."""
        from cellcal import paths  # noqa: PLC0415

        if not callable(getattr(self.robot, "within_safety_limits", None)):
            return []
        self._touch(self.robot)
        open_control = getattr(self.robot, "open_control", None)
        if callable(open_control):
            open_control()
        problems = paths.ask_controller(self.robot, step.waypoints)
        if problems and step.end_run:
            raise PlanError("nothing moved: " + "; ".join(problems))
        return problems

    def _set_tcp(self, step: SetTcp) -> None:
        self._touch(self.robot)
        self.robot.set_tcp(step.T_flange_tcp)


def _q6(q) -> Optional[list[float]]:
    q = np.asarray(q, dtype=float).reshape(-1) if q is not None else np.zeros(0)
    return [float(x) for x in q] if q.size == 6 and np.all(np.isfinite(q)) else None
