"""The steps a procedure yields, and the procedures of a run made of them.

A procedure is a generator: it yields a step, the engine carries it out and sends the result
back (``result = yield Move(...)``). A device error while carrying out a step is thrown into
the procedure at that ``yield`` (``generator.throw``): the procedure may catch it (skip a pose
the robot cannot reach) or let it end the run. Units: metres and radians; poses are
``cellcal.geometry.Pose`` (``T_base_flange``: the flange in the robot base frame).

============  ===========================================  ==============================
step          what the engine does                          what it sends back
============  ===========================================  ==============================
CheckDevices  connects every device and reads it once;     ``RobotInfo``
              raises ``DeviceCheckError`` listing all
              that fail (nothing moved)
Move          moves the robot (joints ``q`` when given,     the ``RobotState``
              else a linear move of the flange)
Settle        waits until the robot is still, then          the ``RobotState``
              ``dwell_s``
Measure       reads the robot state, then the sensor        ``Measurement``
              (``averaging`` reads, outliers rejected)
Prompt        asks the person (yes/no, or "press Enter")    ``bool`` (Enter counts as yes)
Record        appends the last measurement to the dataset   the ``Sample`` written
              (flushed and fsynced)
SetTcp        sets the robot's active TCP                   ``None``
AskController asks the controller about poses (its own      the refusals (``end_run=False``)
              safety limits); a refusal ends the run        or ``[]``
============  ===========================================  ==============================
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Optional

import numpy as np

from cellcal.errors import PlanError, Unreachable
from cellcal.geometry import Pose
from cellcal.paths import Waypoint
from cellcal.planning import PlannedPose
from cellcal.protocols import RobotState


@dataclass(frozen=True)
class CheckDevices:
    """Connect to the robot and the sensor and read each once (sensor read within
    ``timeout_s``)."""

    timeout_s: float = 1.0


@dataclass(frozen=True)
class Move:
    """Move to a plan pose. ``q`` (rad) when known: a joint move; otherwise a linear one.
    ``joint_speed_rad_s``: a cap below the cell's joint speed for this move (the sensor-speed
    limit of ``cellcal.paths``), ``None`` for none. ``replaces``: the id of the plan pose this
    one stands in for (a replacement, not counted as another pose of the plan)."""

    pose_id: Any
    T_base_flange: Pose
    q: Optional[np.ndarray] = None
    joint_speed_rad_s: Optional[float] = None
    replaces: Any = None


@dataclass(frozen=True)
class Settle:
    """Wait for the robot to be still (speed below ``speed_rad_s``), then ``dwell_s`` more."""

    dwell_s: float = 0.0
    speed_rad_s: float = 1e-3
    timeout_s: float = 10.0


@dataclass(frozen=True)
class Measure:
    """Read the sensor ``averaging`` times (timeout per read ``timeout_s``)."""

    averaging: int = 1
    timeout_s: float = 1.0


@dataclass(frozen=True)
class Prompt:
    """Ask the person. ``enter=True``: wait for Enter (after jogging), otherwise yes/no."""

    text: str
    enter: bool = False
    default: bool = False


@dataclass(frozen=True)
class Record:
    """Write the last measurement as the sample ``pose_id`` of the dataset (``replaces`` as
    in ``Move``)."""

    pose_id: Any
    replaces: Any = None


@dataclass(frozen=True)
class AskController:
    """Ask the robot's controller whether it accepts every pose of the run (its own safety
    limits and kinematics: ``cellcal.paths.ask_controller``); ``waypoints`` are
    ``cellcal.paths.Waypoint``. Opens the control link of a robot that has one, so it comes
    after the operator approved motion. ``end_run``: a refused pose ends the run
    (``PlanError``, nothing moved); otherwise the refusals are sent back (a list of texts,
    empty when all pass)."""

    waypoints: tuple
    end_run: bool = True


@dataclass(frozen=True)
class SetTcp:
    """Set the robot's active TCP to ``T_flange_tcp``."""

    T_flange_tcp: Pose


@dataclass
class Measurement:
    """Points in the sensor frame (N, 3), m, and the robot state read just before them;
    ``extra`` is what the dataset sample keeps of the averaging (spread, read counts)."""

    points: np.ndarray
    state: RobotState
    spread_m: Optional[float] = None
    reads: int = 1
    extra: dict = field(default_factory=dict)


# procedures ---------------------------------------------------------------------------------

def check_devices(timeout_s: float):
    """The device check before anything moves; returns the robot's ``RobotInfo``."""
    return (yield CheckDevices(timeout_s))


def jogged_home(timeout_s: float):
    """Wait for the person to jog the robot, then read the pose and check the sensor sees the
    reference there. Returns the home ``PlannedPose`` (id -1); ``None`` when no Enter came."""
    if not (yield Prompt("Jog the robot until the sensor sees the reference, then",
                         enter=True)):
        return None
    m = yield Measure(timeout_s=timeout_s)
    if len(m.points) == 0:
        raise PlanError("at the jogged pose the sensor sees no point of the reference: "
                        "jog closer (inside the sensor's range) and try again")
    return PlannedPose(-1, m.state.T_base_flange, np.asarray(m.state.q, dtype=float))


def visit_home(home: PlannedPose, timeout_s: float, what: str,
               joint_speeds: Optional[dict] = None):
    """Move to the home pose and check the sensor sees the reference there."""
    yield Move(home.id, home.T_base_flange, home.q, (joint_speeds or {}).get(home.id))
    yield Settle()
    m = yield Measure(timeout_s=timeout_s)
    if len(m.points) == 0:
        raise PlanError(f"at the home pose the sensor sees no point of the reference: check "
                        f"{what} (home), the reference position and the sensor's range, and "
                        "whether the sensor itself has moved (knocked or swapped: then "
                        "recalibrate)")
    return m


def measure_poses(poses: list[PlannedPose], done_ids: set, averaging: int = 1,
                  timeout_s: float = 1.0, dwell_s: float = 0.0,
                  skipped: Optional[list] = None, spares=None,
                  say: Optional[Callable[[str], None]] = None, notes: Optional[dict] = None,
                  joint_speeds: Optional[dict] = None):
    """Visit, measure and record every pose not yet in ``done_ids``, in plan order
    (``joint_speeds``: pose id -> joint speed cap of the move to it, rad/s). A pose the
    robot refuses as out of reach (``Unreachable``, nothing moved) is skipped and listed in
    ``skipped`` as ``(id, reason)``; any other device error ends the run.

    A pose where the sensor saw nothing is measured once more at once (a glitch, a speck of
    dust); still empty, it is recorded as it is (the dataset keeps it, so a resume does not
    visit it again) and, with ``spares`` (``.nearest(at, then)`` -> an unused candidate whose
    paths from ``at`` and on to the next pose ``then`` pass the run's checks, with the joint
    speed caps of those moves, or None; see ``cellcal.procedures.retry``), the nearest such
    candidate the controller also accepts (``AskController``) is visited instead and recorded
    under the id ``"<id>r"``. What happened is said at once
    (``say``) and kept in ``notes`` (pose id -> text) for the report. Returns the number of
    samples recorded."""
    say = say or (lambda text: None)
    notes = notes if notes is not None else {}
    speeds = dict(joint_speeds or {})
    todo = [p for p in poses if p.id not in done_ids]
    recorded = 0
    for k, pose in enumerate(todo):
        try:
            yield Move(pose.id, pose.T_base_flange, pose.q, speeds.get(pose.id))
        except Unreachable as e:
            if skipped is not None:
                skipped.append((pose.id, str(e)))
            continue
        yield Settle(dwell_s=dwell_s)
        m = yield Measure(averaging=averaging, timeout_s=timeout_s)
        if len(m.points) == 0:
            m = yield Measure(averaging=averaging, timeout_s=timeout_s)
            if len(m.points):
                notes[pose.id] = "nothing seen at first, seen when measured again"
                say(f"pose {pose.id}: nothing seen at first; measured again: seen")
        yield Record(pose.id)
        recorded += 1
        if len(m.points):
            continue
        then = todo[k + 1] if k + 1 < len(todo) else None
        recorded += yield from _replace(pose, then, spares, say, notes, averaging, timeout_s,
                                        dwell_s, speeds)
    return recorded


def _replace(pose: PlannedPose, then: Optional[PlannedPose], spares, say, notes: dict,
             averaging: int, timeout_s: float, dwell_s: float, speeds: dict):
    """Visit and record the nearest unused candidate whose paths pass the run's checks instead
    of ``pose`` (nothing seen there, twice); ``then``: the run's next pose, whose joint speed
    cap in ``speeds`` becomes that of the path from the replacement. Returns the samples
    recorded (0 or 1)."""
    rid = f"{pose.id}r"
    while True:
        found = spares.nearest(pose, then) if spares is not None else None
        if found is None:
            break
        # the controller's own limits, as for the approved plan's poses
        refused = yield AskController((Waypoint(f"the replacement {rid}", found[0].T_base_flange,
                                                found[0].q),), end_run=False)
        if not refused:
            break
        spares.refused.append("; ".join(refused))
    if found is None:
        why = "; ".join(getattr(spares, "refused", [])[-3:])
        notes[pose.id] = "nothing seen twice; no unused candidate left to replace it" + \
            (f" (paths refused: {why})" if why else "")
        say(f"[yellow]pose {pose.id}: the sensor saw nothing, twice; no candidate left to "
            f"replace it{f' whose paths pass the checks ({why})' if why else ''}[/yellow]")
        return 0
    spare, (cap_there, cap_on) = found
    if then is not None:
        speeds[then.id] = cap_on
    d_mm = float(np.linalg.norm(spare.T_base_flange.t - pose.T_base_flange.t)) * 1000
    try:
        yield Move(rid, spare.T_base_flange, spare.q, cap_there, replaces=pose.id)
    except Unreachable as e:
        notes[pose.id] = f"nothing seen twice; its replacement {rid} is out of reach ({e})"
        say(f"[yellow]pose {pose.id}: the sensor saw nothing, twice; the replacement {rid} "
            f"is out of reach: {e}[/yellow]")
        return 0
    yield Settle(dwell_s=dwell_s)
    m = yield Measure(averaging=averaging, timeout_s=timeout_s)
    yield Record(rid, replaces=pose.id)
    seen = "seen" if len(m.points) else "nothing seen there either"
    notes[pose.id] = f"nothing seen twice; replaced by pose {rid} ({d_mm:.0f} mm away)"
    notes[rid] = f"replacement of pose {pose.id}: {seen}"
    say(f"[yellow]pose {pose.id}: the sensor saw nothing, twice: replaced by the nearest "
        f"unused candidate {rid}, {d_mm:.0f} mm away ({seen})[/yellow]")
    return 1


def run_poses(home: PlannedPose, poses: list[PlannedPose], done: set, timeout_s: float,
              what: str, skipped: Optional[list] = None, spares=None,
              say: Optional[Callable[[str], None]] = None, notes: Optional[dict] = None,
              joint_speeds: Optional[dict] = None, waypoints: tuple = ()):
    """A calibration, verification or simulation run: the controller asked about
    ``waypoints`` (when given), home (checked), then every pose (empty poses retried and
    replaced as ``measure_poses`` says)."""
    if waypoints:
        yield AskController(tuple(waypoints))
    yield from visit_home(home, timeout_s, what, joint_speeds)
    return (yield from measure_poses(poses, done, timeout_s=timeout_s, skipped=skipped,
                                     spares=spares, say=say, notes=notes,
                                     joint_speeds=joint_speeds))


def set_tcp(T_flange_tcp: Pose):
    """Set the robot's active TCP (the write-back)."""
    yield SetTcp(T_flange_tcp)
