"""Printing poses and solve results for people: mm and degrees, always with units."""

from __future__ import annotations

import numpy as np
from rich.console import Console
from rich.table import Table

from cellcal.geometry import Pose
from cellcal.result import SolveResult

AXES = "xyz"


def fmt_mm(v_m) -> str:
    return "—" if v_m is None else f"{v_m * 1e3:.4f} mm"


def fmt_deg(v_rad) -> str:
    return "—" if v_rad is None else f"{np.degrees(v_rad):.4f}°"


def pose_table(title: str, pose: Pose) -> Table:
    """A pose in the conventions users meet: UR, KUKA ABC, RPY, ABB quaternion."""
    t = Table(title=title, show_header=True, header_style="bold")
    t.add_column("convention")
    t.add_column("value")
    ur = pose.as_ur()
    t.add_row("UR pose (m, rad)", "[" + ", ".join(f"{v:.6f}" for v in ur) + "]")
    t.add_row("UR pendant (mm, rotation vector rad)",
              ", ".join(f"{v * 1e3:.3f}" for v in ur[:3]) + " | "
              + ", ".join(f"{v:.5f}" for v in ur[3:]))
    k = pose.as_kuka()
    t.add_row("KUKA X Y Z (mm) A B C (°)", " ".join(f"{v:.3f}" for v in k[:3]) + " | "
              + " ".join(f"{v:.4f}" for v in k[3:]))
    rpy = np.degrees(pose.as_rpy())
    t.add_row("roll pitch yaw (°)", " ".join(f"{v:.4f}" for v in rpy))
    trans, q = pose.as_abb()
    t.add_row("ABB trans (mm), rot [q1..q4]", " ".join(f"{v:.3f}" for v in trans) + " | "
              + " ".join(f"{v:.6f}" for v in q))
    return t


def print_result(result: SolveResult, frame: str, console: Console | None = None) -> None:
    """The result for people; an unconverged result prints no numbers."""
    console = console or Console()
    if not result.converged:
        console.print(f"[bold red]The solve did not converge[/] ({result.message}, "
                      f"{result.iterations} iterations): no result is given.")
        return
    console.print(pose_table(f"Sensor pose {frame}", result.sensor_pose))
    if result.method == "roebrock2006":
        console.print("One-sigma uncertainty: none (the seed paper's method does not estimate "
                      "it; use the default method for figures you can trust)")
    else:
        _print_std(result, console)
    _print_reference_and_fit(result, console)


def _print_std(result: SolveResult, console: Console) -> None:
    t = Table(title="One-sigma uncertainty (— held or unobservable)", header_style="bold")
    t.add_column("axis")
    t.add_column("position")
    t.add_column("orientation (about the sensor's axis)")
    for k in range(3):
        t.add_row(AXES[k], fmt_mm(result.std_position[k]), fmt_deg(result.std_orientation[k]))
    console.print(t)


def _print_reference_and_fit(result: SolveResult, console: Console) -> None:
    ref = result.reference
    if ref.kind == "plane":
        console.print(f"Reference plane: normal [{', '.join(f'{v:.6f}' for v in ref.normal)}], "
                      f"offset {ref.offset * 1e3:.4f} mm")
    else:
        console.print(f"Reference sphere: centre [{', '.join(f'{v * 1e3:.4f}' for v in ref.center)}]"
                      f" mm, radius {ref.radius * 1e3:.4f} mm")
    console.print(f"Residuals: rms {result.rms * 1e3:.4f} mm, max {result.max_abs * 1e3:.4f} mm, "
                  f"{result.outliers} outlier point(s) down-weighted; {result.iterations} "
                  f"iterations ({result.method}"
                  + (", global start" if result.global_start else "") + ")")
    if result.noise is not None:
        n = result.noise
        console.print(f"Noise model: sensor {n.sensor_m * 1e3:.4f} mm, robot "
                      f"{n.robot_position_m * 1e3:.4f} mm / {np.degrees(n.robot_orientation_rad):.5f}°")
    if result.unobservable:
        console.print("[bold yellow]The data cannot determine:[/]")
        for d in result.unobservable:
            console.print(f"  - {d.text} (held at its first guess)")
