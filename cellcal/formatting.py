"""Poses, results and exports for people: mm and degrees on screen, always with units.

The one place for human formatting: ``mm``/``deg`` (numbers with units), ``pendant_values`` (the
UR pendant's TCP view: X, Y, Z in mm and the rotation vector RX, RY, RZ in degrees, menu
``Installation > General > TCP``), ``pose_table`` (every convention), ``print_result`` (a solve
result) and ``export_lines`` (the values to type into a UR, KUKA, ABB or FANUC controller).

Conventions (``cellcal.geometry``): KUKA ``{X, Y, Z, A, B, C}`` mm/deg with ``Rz(A) Ry(B)
Rx(C)``; ABB trans in mm, rot quaternion ``[w, x, y, z]``; FANUC ``X Y Z W P R`` mm/deg with
``Rz(R) Ry(P) Rx(W)``. The pose is ``T_flange_sensor`` for ``mount: flange`` (a tool, TCP) or
``T_base_sensor`` for ``mount: cell`` (a base / user frame, not a TCP).
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from cellcal import frames
from cellcal.geometry import Pose

AXES = "xyz"
#: where a TCP is entered on a UR pendant (PolyScope)
UR_TCP_MENU = "Installation > General > TCP"
UR_FEATURE_MENU = "Installation > Features"


def mm(x: Optional[float], nd: int = 3, sig: int = 0) -> str:
    """A length in m shown in mm with its unit (``n/a`` for ``None``): ``nd`` decimals, more
    where needed to show ``sig`` significant digits."""
    return "n/a" if x is None else f"{x * 1000.0:.{_decimals(x * 1000.0, nd, sig)}f} mm"


def deg(x: Optional[float], nd: int = 4, sig: int = 0) -> str:
    """An angle in rad shown in degrees with its unit (``n/a`` for ``None``); ``nd`` and
    ``sig`` as in ``mm``."""
    return "n/a" if x is None else f"{np.degrees(x):.{_decimals(np.degrees(x), nd, sig)}f} deg"


def _decimals(v: float, nd: int, sig: int) -> int:
    if not sig or not np.isfinite(v) or v == 0:
        return nd
    return int(min(max(nd, sig - 1 - np.floor(np.log10(abs(v)))), 12))


def pendant_values(T: Pose) -> dict[str, float]:
    """The UR pendant's view of a pose: ``X_mm, Y_mm, Z_mm`` and the rotation vector
    ``RX_deg, RY_deg, RZ_deg`` (axis times angle, in degrees; not Euler angles)."""
    x, y, z, rx, ry, rz = T.as_ur()
    d = 180.0 / np.pi
    return {"X_mm": x * 1000.0, "Y_mm": y * 1000.0, "Z_mm": z * 1000.0,
            "RX_deg": rx * d, "RY_deg": ry * d, "RZ_deg": rz * d}


def pendant_text(T: Pose) -> str:
    """``X 1.000 mm, Y ..., RX 0.1000 deg, ... (rotation vector, unit degrees)``."""
    p = pendant_values(T)
    return (f"X {p['X_mm']:.3f} mm, Y {p['Y_mm']:.3f} mm, Z {p['Z_mm']:.3f} mm, "
            f"RX {p['RX_deg']:.4f} deg, RY {p['RY_deg']:.4f} deg, RZ {p['RZ_deg']:.4f} deg "
            "(rotation vector, pendant unit set to degrees)")


def pose_table(title: str, pose: Pose, mount: str = "flange"):
    """A pose in the conventions users meet: UR, UR pendant (the TCP menu for a tool, the
    features menu for a sensor standing in the cell), KUKA ABC, RPY, ABB quaternion."""
    from rich.table import Table  # noqa: PLC0415

    t = Table(title=title, show_header=True, header_style="bold")
    t.add_column("convention")
    t.add_column("value")
    ur = pose.as_ur()
    t.add_row("UR pose (m, rad)", "[" + ", ".join(f"{v:.6f}" for v in ur) + "]")
    menu = UR_TCP_MENU if frames.sensor_is_tool(mount) else \
        f"{UR_FEATURE_MENU}, plane/point in base"
    t.add_row(f"UR pendant ({menu})", pendant_text(pose))
    k = pose.as_kuka()
    t.add_row("KUKA X Y Z (mm) A B C (°)", " ".join(f"{v:.3f}" for v in k[:3]) + " | "
              + " ".join(f"{v:.4f}" for v in k[3:]))
    rpy = np.degrees(pose.as_rpy())
    t.add_row("roll pitch yaw (°)", " ".join(f"{v:.4f}" for v in rpy))
    trans, q = pose.as_abb()
    t.add_row("ABB trans (mm), rot \\[q1..q4]", " ".join(f"{v:.3f}" for v in trans) + " | "
              + " ".join(f"{v:.6f}" for v in q))
    return t


def export_lines(T: Pose, mount: str = "flange", name: str = "sensor") -> list[str]:
    """Lines giving ``T`` in the UR (pendant and URScript), KUKA, ABB and FANUC conventions."""
    x, y, z = T.t * 1000.0
    rx, ry, rz = T.as_ur()[3:]
    roll, pitch, yaw = np.degrees(T.as_rpy())
    X, Y, Z, A, B, C = T.as_kuka()
    trans, q = T.as_abb()
    f3 = lambda v: f"{v:.3f}"  # noqa: E731
    if frames.sensor_is_tool(mount):
        return [
            f"UR pendant ({UR_TCP_MENU}): {pendant_text(T)}; as RPY: {roll:.4f}, {pitch:.4f}, "
            f"{yaw:.4f} deg",
            f"URScript (m, rad): set_tcp(p[{T.t[0]:.6f}, {T.t[1]:.6f}, {T.t[2]:.6f}, "
            f"{rx:.6f}, {ry:.6f}, {rz:.6f}])",
            f"KUKA: TOOL_DATA[1]={{X {f3(X)},Y {f3(Y)},Z {f3(Z)},A {A:.4f},B {B:.4f},C {C:.4f}}}",
            f"ABB: PERS tooldata t_{name}:=[TRUE,[[{f3(trans[0])},{f3(trans[1])},"
            f"{f3(trans[2])}],[{q[0]:.6f},{q[1]:.6f},{q[2]:.6f},{q[3]:.6f}]],"
            "[1,[0,0,1],[1,0,0,0],0,0,0]];  (load data: enter the sensor's mass and centre)",
            f"FANUC: UTOOL X {f3(x)} Y {f3(y)} Z {f3(z)} W {roll:.4f} P {pitch:.4f} "
            f"R {yaw:.4f}",
        ]
    return [
        f"UR pendant ({UR_FEATURE_MENU}, plane/point in base): {pendant_text(T)}",
        f"KUKA: BASE_DATA[1]={{X {f3(X)},Y {f3(Y)},Z {f3(Z)},A {A:.4f},B {B:.4f},C {C:.4f}}}",
        f"ABB: PERS wobjdata wobj_{name}:=[FALSE,TRUE,\"\",[[{f3(trans[0])},{f3(trans[1])},"
        f"{f3(trans[2])}],[{q[0]:.6f},{q[1]:.6f},{q[2]:.6f},{q[3]:.6f}]],"
        "[[0,0,0],[1,0,0,0]]];",
        f"FANUC: UFRAME X {f3(x)} Y {f3(y)} Z {f3(z)} W {roll:.4f} P {pitch:.4f} "
        f"R {yaw:.4f}",
    ]


def new_console(**kw):
    """A rich ``Console`` (keywords as rich's) for every command: a closed stdout raises
    ``BrokenPipeError``, which the command line turns into its quiet exit 141 (rich's own
    answer is ``SystemExit(1)``)."""
    from rich.console import Console  # noqa: PLC0415

    class _Console(Console):
        def on_broken_pipe(self) -> None:
            self.quiet = True
            raise BrokenPipeError("stdout closed")

    return _Console(**kw)


def print_result(result, mount: str, console=None) -> None:
    """A ``SolveResult`` for people; an unconverged result prints no numbers."""
    console = console or new_console()
    if not result.converged:
        console.print(f"[bold red]The solve did not converge[/] in {result.iterations} "
                      f"iterations: no result is given ({result.message}).")
        return
    if result.determines_nothing:
        console.print("[bold red]The data determine none of the sensor pose's six "
                      "components[/]: no pose is given (see below for what cannot be "
                      "determined).")
        _print_reference_and_fit(result, console)
        return
    console.print(pose_table(f"Sensor pose {frames.tool_frame_name(mount)}",
                             result.sensor_pose, mount))
    if result.method == "roebrock2006":
        console.print("One-sigma uncertainty: none (the seed paper's method does not estimate "
                      "it; use the default method for figures you can trust)")
    else:
        _print_std(result, console)
    _print_reference_and_fit(result, console)


def _print_reference(ref, console) -> None:
    if ref.kind == "plane":
        console.print(f"Reference plane: normal [{', '.join(f'{v:.6f}' for v in ref.normal)}], "
                      f"offset {ref.offset * 1e3:.4f} mm")
    else:
        console.print(f"Reference sphere: centre [{', '.join(f'{v * 1e3:.4f}' for v in ref.center)}]"
                      f" mm, radius {ref.radius * 1e3:.4f} mm")


def _print_std(result, console) -> None:
    """One table: the noise model's one-sigma, the leave-one-pose-out jackknife's and the
    larger (what tolerances are judged on), position along the parent frame's axes and
    orientation about the sensor's own, at least two significant digits."""
    from rich.table import Table  # noqa: PLC0415

    t = Table(title="One-sigma uncertainty (tolerances use the larger; n/a: held or "
                    "unobservable)", header_style="bold")
    for c in ("", "noise model", "jackknife", "larger"):
        t.add_column(c)
    empirical = result.std_position_empirical + result.std_orientation_empirical
    larger = result.std_position_larger + result.std_orientation_larger
    for k, model in enumerate(result.std_position + result.std_orientation):
        show = (lambda v: mm(v, 4, sig=2)) if k < 3 else (lambda v: deg(v, 4, sig=2))
        label = AXES[k] if k < 3 else f"r{AXES[k - 3]} (about the sensor's {AXES[k - 3]})"
        t.add_row(label, show(model), show(empirical[k]), show(larger[k]))
    console.print(t)


def _print_reference_and_fit(result, console) -> None:
    if not result.determines_nothing:   # else the first guess's reference: no figure of the data
        _print_reference(result.reference, console)
    console.print(f"Residuals: rms {result.rms * 1e3:.4f} mm, max {result.max_abs * 1e3:.4f} mm, "
                  f"{result.outliers} outlier point(s) down-weighted; {result.iterations} "
                  f"iterations ({result.method}"
                  + (", global start" if result.global_start else "") + ")")
    if result.noise is not None:
        n = result.noise
        console.print(f"Noise model: sensor {n.sensor_m * 1e3:.4f} mm, robot "
                      f"{n.robot_position_m * 1e3:.4f} mm / "
                      f"{np.degrees(n.robot_orientation_rad):.5f} deg")
    if result.unobservable:
        console.print("[bold yellow]The data cannot determine:[/]")
        for d in result.unobservable:
            console.print(f"  - {d.text} (held at its first guess)")
