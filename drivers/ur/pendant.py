"""Write-back of a calibrated tool frame to a UR: the pendant's values and the URScript line.

``setTcp`` over RTDE (``UrRobot.set_tcp``) changes the active TCP of the running program only;
it is lost when the program stops and is not saved in the robot's installation. To keep it,
a person enters it on the pendant (Installation > General > TCP) and saves the installation.

The pendant shows a TCP as X, Y, Z in mm and RX, RY, RZ as the components of the rotation
vector (axis times angle), in degrees when the unit is set to degrees (rad otherwise); these
are not Euler angles.
"""

from __future__ import annotations

import math

from cellcal.geometry import Pose


def pendant_tcp_values(T_flange_tcp: Pose) -> dict[str, float]:
    """``{"X_mm", "Y_mm", "Z_mm", "RX_deg", "RY_deg", "RZ_deg"}``: rotation vector in degrees."""
    x, y, z, rx, ry, rz = T_flange_tcp.as_ur()
    d = 180.0 / math.pi
    return {"X_mm": x * 1000.0, "Y_mm": y * 1000.0, "Z_mm": z * 1000.0,
            "RX_deg": rx * d, "RY_deg": ry * d, "RZ_deg": rz * d}


def urscript_set_tcp(T_flange_tcp: Pose) -> str:
    """``set_tcp(p[x, y, z, rx, ry, rz])`` in m and rad (URScript's own units)."""
    v = T_flange_tcp.as_ur()
    return "set_tcp(p[" + ", ".join(f"{c:.6f}" for c in v) + "])"


def write_back_text(T_flange_tcp: Pose) -> str:
    """The lines to hand a person after ``set_tcp``: what was done, and how to keep it."""
    p = pendant_tcp_values(T_flange_tcp)
    return "\n".join([
        "The TCP was set in the running program only (ur_rtde setTcp); it is lost when the",
        "program stops and is not saved in the installation. To keep it, enter on the pendant",
        "(Installation > General > TCP, then save the installation):",
        f"  X = {p['X_mm']:.3f} mm   Y = {p['Y_mm']:.3f} mm   Z = {p['Z_mm']:.3f} mm",
        f"  RX = {p['RX_deg']:.4f} deg   RY = {p['RY_deg']:.4f} deg   RZ = {p['RZ_deg']:.4f} deg"
        "   (rotation vector, unit set to degrees)",
        "or put this line at the start of the robot program:",
        "  " + urscript_set_tcp(T_flange_tcp),
    ])
