"""``cellcal convert``: one pose printed in every convention (UR, matrix, KUKA, ABB, RPY).

Input conventions (see ``cellcal.geometry``): ``--ur x y z rx ry rz`` (m, rad), ``--kuka X Y Z A B
C`` (mm, deg), ``--abb x y z q1 q2 q3 q4`` (mm, quaternion w x y z), ``--rpy x y z roll pitch yaw``
(m, deg), ``--matrix`` 16 numbers row by row (m).

Every number may be negative in any float syntax (``-1.2e-16``, as ``--json`` prints them), so
the command's own output can be fed back. Input no pose can have is refused with the option and
the likely slip (exit 2, as every bad option): a number that is not finite; a position in metres
beyond any robot's reach (``REACH_M``: millimetres given?), or in millimetres beyond it; a
UR rotation vector longer than 2 pi (degrees given?); a ``--matrix`` whose bottom row is not
0 0 0 1 or whose rotation part is not a rotation (sheared, scaled, a reflection). Nothing that
is not finite is ever printed.
"""

from __future__ import annotations

import math
import re

from cellcal.errors import UsageError

_COUNTS = {"ur": 6, "kuka": 6, "abb": 7, "rpy": 6, "matrix": 16}
_METRES = ("ur", "rpy", "matrix")   # the options whose position is in metres (the others mm)

REACH_M = 10.0      # no robot's flange or tool is farther from its base: a position beyond is mm
MATRIX_TOL = 1e-5   # largest |R^T R - I| and bottom-row error of a --matrix: one printed with 6
#                     decimals is off by up to 1.7e-6, a shear or scale that matters by far more

# argparse takes an argument that starts with "-" for an option unless it matches the parser's
# negative-number pattern, which in Python 3.11 knows only "-1" and "-1.5": "-1e-3" and
# "-1.2e-16" (what --json prints) ended as "expected 6 arguments". This subparser, and only it
# (the other commands keep argparse's own), takes every negative literal float() reads as a
# value: digits with "_", a fraction, an exponent, inf, infinity, nan (-inf and -nan then reach
# the finiteness check). None of its options looks like a negative number, so none is shadowed.
_DIGITS = r"\d(?:_?\d)*"
NEGATIVE_NUMBER = re.compile(
    rf"^-(?:(?:{_DIGITS}(?:\.(?:{_DIGITS})?)?|\.{_DIGITS})(?:e[+-]?{_DIGITS})?"
    r"|inf(?:inity)?|nan)$", re.IGNORECASE)


def register(subparsers) -> None:
    p = subparsers.add_parser("convert", help="print a pose in the other conventions")
    p._negative_number_matcher = NEGATIVE_NUMBER   # see NEGATIVE_NUMBER
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--ur", nargs=6, type=float, metavar="V", help="x y z rx ry rz (m, rad)")
    g.add_argument("--kuka", nargs=6, type=float, metavar="V", help="X Y Z A B C (mm, deg)")
    g.add_argument("--abb", nargs=7, type=float, metavar="V", help="x y z q1 q2 q3 q4 (mm, wxyz)")
    g.add_argument("--rpy", nargs=6, type=float, metavar="V", help="x y z roll pitch yaw (m, deg)")
    g.add_argument("--matrix", nargs=16, type=float, metavar="V", help="4x4 row by row (m)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler=run)


def _check_matrix(T) -> None:
    """A ``UsageError`` unless ``T`` (4x4) is homogeneous and its rotation part a rotation up to
    ``MATRIX_TOL`` (its sign, a reflection, is left to ``Pose.from_matrix``)."""
    import numpy as np  # noqa: PLC0415

    bottom = T[3]
    if np.max(np.abs(bottom - [0.0, 0.0, 0.0, 1.0])) > MATRIX_TOL:
        raise UsageError("--matrix: the bottom row is " + " ".join(f"{v:g}" for v in bottom)
                         + ", not 0 0 0 1 (the matrix given column by column, transposed?)")
    R = T[:3, :3]
    with np.errstate(over="ignore", invalid="ignore"):
        dev = float(np.max(np.abs(R.T @ R - np.eye(3))))
    if not dev <= MATRIX_TOL:
        raise UsageError(f"--matrix: the rotation part is not a rotation (R^T R differs from I "
                         f"by {dev:.3g}; a sheared or scaled matrix?)")


def parse(args):
    """The pose given on the command line (``cellcal.geometry.Pose``)."""
    import numpy as np  # noqa: PLC0415

    from cellcal.geometry import Pose  # noqa: PLC0415
    from cellcal.units_check import TWO_PI  # noqa: PLC0415

    for name in _COUNTS:
        v = getattr(args, name)
        if v is None:
            continue
        v = np.array(v, dtype=float)
        if not np.all(np.isfinite(v)):
            raise UsageError(f"--{name}: numbers must be finite")
        reach = math.hypot(*(v[[3, 7, 11]] if name == "matrix" else v[:3]))   # no overflow
        if name in _METRES and reach > REACH_M:
            raise UsageError(f"--{name}: a position {reach:g} m from the origin "
                             f"(beyond any robot's reach, more than {REACH_M:g} m): millimetres "
                             "given? positions are in metres")
        if name not in _METRES and reach > REACH_M * 1000.0:
            raise UsageError(f"--{name}: a position {reach:g} mm from the origin "
                             f"(beyond any robot's reach, more than {REACH_M * 1000:g} mm): "
                             "micrometres given? positions are in millimetres")
        turn = math.hypot(*v[3:6])
        if name == "ur" and turn > TWO_PI:
            # any rotation is one of at most pi: beyond 2 pi is no rotation vector in radians
            raise UsageError(f"--ur: a rotation vector {turn:g} long (more than 2 pi; "
                             "any rotation is one at most pi long): degrees given? a UR "
                             "rotation vector is in radians")
        try:
            if name == "ur":
                return Pose.from_ur(v)
            if name == "kuka":
                return Pose.from_kuka(v)
            if name == "abb":
                q = v[3:]
                n = math.hypot(*q)       # finite for numbers near 1e308 too
                if n < 1e-9:
                    raise UsageError("--abb: the quaternion must not be zero")
                return Pose.from_abb(v[:3], q / n)
            if name == "rpy":
                return Pose.from_rpy(v[:3], np.radians(v[3:]))
            T = v.reshape(4, 4)
            _check_matrix(T)
            return Pose.from_matrix(T)
        except ValueError as e:
            raise UsageError(f"--{name}: {e}") from None
    raise UsageError("give one pose")


def _given(args) -> str:
    return next((n for n in _COUNTS if getattr(args, n) is not None), "")


def run(args) -> int:
    import json  # noqa: PLC0415

    import numpy as np  # noqa: PLC0415

    pose = parse(args)
    with np.errstate(all="ignore"):   # an overflow is refused below, not warned about
        trans, q = pose.as_abb()
        values = {"ur": pose.as_ur().tolist(), "matrix": pose.as_matrix().tolist(),
                  "kuka": pose.as_kuka().tolist(),
                  "abb": {"trans_mm": trans.tolist(), "rot": q.tolist()},
                  "rpy_deg": np.degrees(pose.as_rpy()).tolist()}
    # every convention printed (the table's too) is one of these: none may be inf or nan, which
    # json.dumps would print as Infinity / NaN (not JSON) and the table as a plausible "inf"
    flat = np.concatenate([np.ravel(values[k]) for k in ("ur", "matrix", "kuka", "rpy_deg")]
                          + [trans, q])
    if not np.all(np.isfinite(flat)):
        raise UsageError(f"--{_given(args)}: the pose's values do not fit in floating point "
                         "(one would print as inf or nan): give a pose of a cell's size")
    if args.json:
        print(json.dumps(values, allow_nan=False))
    else:
        from cellcal.formatting import new_console, pose_table  # noqa: PLC0415
        new_console().print(pose_table("Pose", pose))
    return 0
