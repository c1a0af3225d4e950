"""``cellcal convert``: one pose printed in every convention (UR, matrix, KUKA, ABB, RPY).

Input conventions (see ``cellcal.geometry``): ``--ur x y z rx ry rz`` (m, rad), ``--kuka X Y Z A B
C`` (mm, deg), ``--abb x y z q1 q2 q3 q4`` (mm, quaternion w x y z), ``--rpy x y z roll pitch yaw``
(m, deg), ``--matrix`` 16 numbers row by row (m).
"""

from __future__ import annotations

from cellcal.errors import UsageError

_COUNTS = {"ur": 6, "kuka": 6, "abb": 7, "rpy": 6, "matrix": 16}


def register(subparsers) -> None:
    p = subparsers.add_parser("convert", help="print a pose in the other conventions")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--ur", nargs=6, type=float, metavar="V", help="x y z rx ry rz (m, rad)")
    g.add_argument("--kuka", nargs=6, type=float, metavar="V", help="X Y Z A B C (mm, deg)")
    g.add_argument("--abb", nargs=7, type=float, metavar="V", help="x y z q1 q2 q3 q4 (mm, wxyz)")
    g.add_argument("--rpy", nargs=6, type=float, metavar="V", help="x y z roll pitch yaw (m, deg)")
    g.add_argument("--matrix", nargs=16, type=float, metavar="V", help="4x4 row by row (m)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler=run)


def parse(args):
    """The pose given on the command line (``cellcal.geometry.Pose``)."""
    import numpy as np  # noqa: PLC0415

    from cellcal.geometry import Pose  # noqa: PLC0415

    for name in _COUNTS:
        v = getattr(args, name)
        if v is None:
            continue
        if not np.all(np.isfinite(v)):
            raise UsageError(f"--{name}: numbers must be finite")
        try:
            if name == "ur":
                return Pose.from_ur(v)
            if name == "kuka":
                return Pose.from_kuka(v)
            if name == "abb":
                q = np.array(v[3:])
                if np.linalg.norm(q) < 1e-9:
                    raise UsageError("--abb: the quaternion must not be zero")
                return Pose.from_abb(v[:3], q / np.linalg.norm(q))
            if name == "rpy":
                return Pose.from_rpy(v[:3], np.radians(v[3:]))
            return Pose.from_matrix(np.array(v).reshape(4, 4))
        except ValueError as e:
            raise UsageError(f"--{name}: {e}") from None
    raise UsageError("give one pose")


def run(args) -> int:
    import json  # noqa: PLC0415

    import numpy as np  # noqa: PLC0415

    pose = parse(args)
    if args.json:
        trans, q = pose.as_abb()
        print(json.dumps({"ur": pose.as_ur().tolist(), "matrix": pose.as_matrix().tolist(),
                          "kuka": pose.as_kuka().tolist(),
                          "abb": {"trans_mm": trans.tolist(), "rot": q.tolist()},
                          "rpy_deg": np.degrees(pose.as_rpy()).tolist()}))
    else:
        from cellcal.formatting import new_console, pose_table  # noqa: PLC0415
        new_console().print(pose_table("Pose", pose))
    return 0
