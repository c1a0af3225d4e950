"""``cellcal history --config CELL.yaml [--json]``: the cell's tool frame and verify errors over
time, from ``CELL.history.jsonl`` (``cellcal.procedures.history``). ``--json`` prints
``{"history": [lines...], "drift_warning": str | null, "path": str}`` (strict JSON). Lines that
are not history lines (not JSON, or a field wrong: ``history.check_line``) are skipped with a
``file:line`` warning on stderr naming the field. Exit 0; 2 no history."""

from __future__ import annotations

import json
import sys


def register(subparsers) -> None:
    p = subparsers.add_parser("history", help="the cell's tool frame and verify errors over time")
    p.add_argument("--config", required=True, metavar="CELL.yaml")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout (m, rad)")
    p.set_defaults(handler=run)


def run(args) -> int:
    import numpy as np  # noqa: PLC0415

    from cellcal.config import load_cell  # noqa: PLC0415
    from cellcal.geometry import Pose  # noqa: PLC0415
    from cellcal.procedures import history  # noqa: PLC0415

    cell = load_cell(args.config)
    entries, warnings = history.load(args.config)
    path = history.history_path(args.config)
    for w in warnings:
        print(w, file=sys.stderr)
    tol = cell.tolerances
    warning = history.drift_warning(entries, tol.verify_rms_mm, tol.drift_horizon_days)
    if args.json:
        # strict JSON: every line was checked (history.check_line), none holds NaN/Infinity
        print(json.dumps({"path": str(path), "drift_warning": warning,
                          "history": [{k: v for k, v in e.items() if k != "_t"}
                                      for e in entries]}, allow_nan=False))
        return 0 if entries else 2
    if not entries:
        print(f"cellcal history: no history yet for {args.config} ({path} is written by every "
              "calibrate and verify)", file=sys.stderr)
        return 2
    # each calibration's change from the first (keyed by the line: two may share a time)
    change = {id(e): (mm, dg) for e, (t, mm, dg) in zip(
        [e for e in entries if e["kind"] == "calibrate" and e.get("pose")],
        history.tool_change(entries))}
    print(f"history of {cell.name} ({path}); verify tolerance {tol.verify_rms_mm:g} mm rms")
    for e in entries:
        when = e["_t"].strftime("%Y-%m-%d %H:%M")
        if e["kind"] == "calibrate":
            T = Pose.from_ur(e["pose"])
            xyz = ", ".join(f"{v * 1000:.3f}" for v in T.t)
            rv = ", ".join(f"{np.degrees(v):.4f}" for v in T.as_ur()[3:])
            mm, dg = change.get(id(e), (0.0, 0.0))
            state = "written back" if e.get("written_back") else "not written back"
            ok = "within tolerances" if e.get("ok") else "OUTSIDE tolerances"
            print(f"{when}  calibrate  tool [{xyz}] mm, rotvec [{rv}] deg; {mm:.3f} mm / "
                  f"{dg:.4f} deg from the first; {ok}, {state}")
        else:
            verdict = "PASS" if e.get("pass") else "FAIL"
            print(f"{when}  verify     rms {e['rms'] * 1000:.4f} mm, largest "
                  f"{e['max_abs'] * 1000:.4f} mm  {verdict}")
    if warning:
        print(f"drift: {warning}")
    return 0
