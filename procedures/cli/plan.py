"""``cellcal plan --config CELL.yaml [--out PLAN.json] [--json] [--candidates N] [--poses N]
[--margin M] [--hold PART] [--robot-error-mm S] [--sim-seeds N]``.

Prints the plan's size, the noise it is designed for and its source, its predicted one-sigma
(mm, degrees) beside the spread of a quick simulation of the plan (``--sim-seeds`` solves in the
simulated world, ``cellcal.drivers.sim.plan_check``, default ``plan.check_seeds``; 0: none) and
the target with its margin, the held parts, the unobservable directions (what the sensor kind
cannot see is named apart), the run's time and the candidates rejected by each check, and writes
the plan file (``cellcal.planfile``: a header with the format, version and the cell's
fingerprint, then the poses in metres, radians, UR poses) to ``--out`` (default
``NAME.plan.json`` in the current folder, NAME the cell's name); ``cellcal calibrate --plan
FILE`` runs it. ``--json`` prints that object instead of the summary and writes a file only with
``--out``. Exit 0 when the targets are met with the margin and nothing but what the sensor kind
cannot see is left open, 3 when the plan is made but misses them or leaves another direction
unobservable.
"""

from __future__ import annotations


def register(subparsers) -> None:
    p = subparsers.add_parser("plan", help="design a checked pose plan and predict its accuracy")
    p.add_argument("--config", required=True, help="cell configuration (YAML)")
    p.add_argument("--out", help="write the plan here (JSON; default NAME.plan.json)")
    p.add_argument("--json", action="store_true", help="print the plan as JSON")
    p.add_argument("--candidates", type=int, help="candidates to draw (default plan.candidates)")
    p.add_argument("--poses", type=int, help="largest plan size (default plan.poses)")
    p.add_argument("--criterion", default="D",
                   help="design criterion: D (default: the fewest poses meeting the target), "
                        "Ds, A, E (greedy)")
    p.add_argument("--seed", type=int, help="candidate seed (default plan.seed)")
    p.add_argument("--margin", type=float, help="share below the target the plan promises "
                                                "(default plan.margin)")
    p.add_argument("--hold", action="append", choices=("position", "orientation", "reference"),
                   help="hold a part at its first guess (besides plan.hold); repeatable")
    p.add_argument("--robot-error-mm", type=float,
                   help="an empirical robot error (one-sigma per axis, mm) to design for "
                        "instead of the data sheet's repeatability")
    p.add_argument("--sim-seeds", type=int,
                   help="simulated solves to check the plan with (default plan.check_seeds)")
    p.set_defaults(handler=run)


def _axes(values, fmt, held: bool = False) -> str:
    return ", ".join(f"{a} {'held' if held else 'undetermined' if v is None else fmt(v, 4)}"
                     for a, v in zip("xyz", values))


def _worst(values, axes) -> float | None:
    vals = [values[k] for k in axes]
    return None if not vals or any(v is None for v in vals) else max(vals)


def promise_lines(p, targets: tuple[float, float], margin: float, held: list[str],
                  blind_rz: bool, check=None) -> list[str]:
    """``predicted X, simulated Y, target Z`` for the worst position and orientation axes."""
    import math  # noqa: PLC0415

    lines = []
    rot_axes = [0, 1] if blind_rz else [0, 1, 2]
    for part, values, scale, unit, tgt, axes in (
            ("position", p.predicted_std_position, 1000.0, "mm", targets[0], [0, 1, 2]),
            ("orientation", p.predicted_std_orientation, 180.0 / math.pi, "deg", targets[1],
             rot_axes)):
        if part in held:
            lines.append(f"  {part:11s} held (not designed for)")
            continue
        w = _worst(values, axes)
        pred = "undetermined" if w is None else f"{w * scale:.4f} {unit}"
        sim = ""
        if check is not None and check.solved:
            s = check.spread[:3] if part == "position" else check.spread[3:]
            sim = f", simulated {max(s[k] for k in axes) * scale:.4f} {unit}"
        lines.append(f"  {part:11s} predicted {pred}{sim}, target {tgt:g} {unit} "
                     f"(plan promises <= {tgt * (1 - margin):.4g} {unit}, worst axis)")
    return lines


def _simulated_over(targets, margin: float, held: list[str], blind_rz: bool,
                    check) -> list[str]:
    """The parts (position, orientation) whose simulated spread is above the plan's promise by
    more than twice the spread's own sampling error (``1 / sqrt(2 n)`` of it, n runs)."""
    import math  # noqa: PLC0415

    if check is None or not check.solved:
        return []
    slack = 1.0 + 2.0 / math.sqrt(2.0 * check.solved)
    rot_axes = [0, 1] if blind_rz else [0, 1, 2]
    over = []
    for part, spread, tgt, axes in (("position", check.spread[:3], targets[0] / 1000.0,
                                     [0, 1, 2]),
                                    ("orientation", check.spread[3:],
                                     math.radians(targets[1]), rot_axes)):
        if part not in held and max(spread[k] for k in axes) > slack * tgt * (1 - margin):
            over.append(part)
    return over


def _blocked_paths(cell, p) -> list[str]:
    """The paths between the plan's poses that break the cell's limits, checked as the
    calibration checks them before anything moves (a plan called reached was refused there:
    "the sensor body leaves the workspace box"; an outside audit). From home: the way to home
    depends on where the arm will be."""
    from cellcal import paths  # noqa: PLC0415

    if p.home.q is None:
        return []
    waypoints = [paths.Waypoint("home", p.home.T_base_flange, p.home.q)] + [
        paths.Waypoint(f"pose #{pp.id}", pp.T_base_flange, pp.q) for pp in p.poses]
    return paths.check_cell_run(cell, p.home.q, waypoints)[0]


def _check_dict(check) -> dict | None:
    """The simulated check for ``--json`` (m, rad about the sensor's axes), or None."""
    if check is None:
        return None
    spread = [None if v != v else float(v) for v in check.spread]      # NaN: none solved
    return {"seeds": check.seeds, "solved": check.solved, "spread_position_m": spread[:3],
            "spread_orientation_rad": spread[3:]}


def summary(p, cell_name: str, targets: tuple[float, float], *, margin: float = 0.0,
            held: list[str] = (), blind_dirs: list = (), time_text: str | None = None,
            noise_text: str | None = None, check=None) -> str:
    from cellcal.formatting import deg, mm  # noqa: PLC0415
    from cellcal.planning import CHECKS  # noqa: PLC0415

    how = (("the fewest meeting the target" if p.target_met else
            "the target not met with the poses allowed") if p.criterion == "D"
           else f"{p.criterion}-optimal greedy")
    lines = [f"plan for {cell_name}: {len(p.poses)} poses chosen ({how}) from "
             f"{p.accepted} checked of {p.candidates} candidates"]
    if noise_text:
        lines.append(f"designed for the noise: {noise_text}")
    lines += ["predicted one-sigma of the sensor pose:",
              "  position    " + _axes(p.predicted_std_position, mm, "position" in held),
              "  orientation " + _axes(p.predicted_std_orientation, deg,
                                       "orientation" in held)]
    if check is not None:
        lines.append(f"checked by simulation ({check.solved} of {check.seeds} simulated runs "
                     f"solved; spread of the solutions about the truth):")
    else:
        lines.append("prediction against the target:")
    lines += promise_lines(p, targets, margin, list(held), bool(blind_dirs), check)
    verdict = "reached" if p.target_met else "NOT reached"
    over = _simulated_over(targets, margin, list(held), bool(blind_dirs), check)
    if p.target_met and over:
        # "reached" beside a simulated spread above the promise read as a contradiction
        verdict += (f" by the prediction, but the simulated spread is above the promise in "
                    f"{' and '.join(over)} by more than its own scatter: the plan may fall "
                    "short (check with more --sim-seeds, or plan with a larger plan.margin)")
    lines.append(f"target {targets[0]:g} mm / {targets[1]:g} deg with a {margin:.0%} margin: "
                 f"{verdict}")
    if held:
        lines.append("held at the first guess: " + ", ".join(held))
    other = [u for u in p.unobservable if u not in blind_dirs]
    if blind_dirs:
        lines.append("left open (the sensor kind cannot see it; not a plan failure):")
        lines += [f"  - {u.text}" for u in blind_dirs]
    if other:
        lines.append("unobservable directions:")
        lines += [f"  - {u.text}" for u in other]
    elif not blind_dirs:
        lines.append("unobservable directions: none")
    if time_text:
        lines.append(f"time of the run: {time_text}")
    lines.append("rejected candidates: " + ", ".join(
        f"{name.replace('_', ' ')} {p.rejected.get(name, 0)}" for name in CHECKS))
    return "\n".join(lines)


def run(args) -> int:
    import json  # noqa: PLC0415
    import sys  # noqa: PLC0415

    from cellcal.config import load_cell  # noqa: PLC0415
    from cellcal.procedures import drivers_factory  # noqa: F401, PLC0415 (the profile check)
    from cellcal.errors import PlanError, UsageError  # noqa: PLC0415
    from cellcal.plan_noise import RobotError, design_noise  # noqa: PLC0415
    from cellcal.planfile import plan_document, write_plan  # noqa: PLC0415
    from cellcal.planning import (CRITERIA, blind, hold_for, plan,  # noqa: PLC0415
                                  plan_time, problem_for)

    if args.candidates is not None and args.candidates < 10:
        raise PlanError(f"--candidates {args.candidates}: at least 10 are needed")
    if args.poses is not None and args.poses < 3:
        raise PlanError(f"--poses {args.poses}: at least 3 are needed")
    if args.criterion not in CRITERIA:
        raise UsageError(f"--criterion {args.criterion}: one of {', '.join(CRITERIA)}")
    if args.margin is not None and not 0 <= args.margin < 1:
        raise PlanError(f"--margin {args.margin}: a share in [0, 1) (0.15 is 15 %)")
    if args.robot_error_mm is not None and not args.robot_error_mm > 0:
        raise PlanError(f"--robot-error-mm {args.robot_error_mm}: must be > 0")
    if args.sim_seeds is not None and args.sim_seeds < 0:
        raise PlanError(f"--sim-seeds {args.sim_seeds}: must be >= 0")
    cell = load_cell(args.config)
    if args.robot_error_mm is not None:
        robot_error = RobotError(args.robot_error_mm / 1000.0, None,
                                 "empirical, given with --robot-error-mm")
    else:
        from cellcal.procedures import history  # noqa: PLC0415

        robot_error = history.robot_error(args.config)
    margin = cell.plan.margin if args.margin is None else args.margin
    p = plan(cell, n_candidates=args.candidates, max_poses=args.poses, criterion=args.criterion,
             seed=args.seed, margin=margin, hold=args.hold, robot_error=robot_error)
    held = hold_for(cell, args.hold)
    problem = problem_for(cell, held)
    blind_dirs = [u for u in p.unobservable if blind(problem, u)]
    if args.out is None and not args.json:
        args.out = f"{cell.name}.plan.json"
    if args.out:
        write_plan(args.out, p, cell)
    blocked = _blocked_paths(cell, p)
    seeds = cell.plan.check_seeds if args.sim_seeds is None else args.sim_seeds
    dn = design_noise(cell, robot_error)
    result = None
    if seeds > 0:
        from cellcal.drivers.sim.plan_check import simulate_plan  # noqa: PLC0415

        # under the noise designed for: with --robot-error-mm 0.1 the check had been made
        # with the data sheet's 0.03 mm beside a prediction for 0.1 (an outside audit)
        result = simulate_plan(cell, [pp.T_base_flange for pp in p.poses], seeds=seeds,
                               hold=held, robot=(dn.noise.robot_position_m,
                                                 dn.noise.robot_orientation_rad))
    if args.json:
        # the plan file's object and what the people's summary says beside it (CI could see
        # no more than target_met; an outside audit)
        print(json.dumps({**plan_document(p, cell), "margin": margin, "held": held,
                          "noise_designed_for": {**dn.noise.to_dict(),
                                                 "robot_source": dn.robot_source},
                          "time_s": round(plan_time(cell, p).total_s, 1),
                          "paths_refused": blocked, "check": _check_dict(result)}))
    else:
        print(summary(p, cell.name, (cell.plan.target_std_mm, cell.plan.target_std_deg),
                      margin=margin, held=held, blind_dirs=blind_dirs,
                      time_text=plan_time(cell, p).text(), noise_text=dn.text(),
                      check=result))
        if args.out:
            print(f"plan written to {args.out}; run it with `cellcal calibrate --config "
                  f"{args.config} --plan {args.out}`")
    for problem in blocked:
        print(f"cellcal plan: {problem}: `cellcal calibrate` will refuse this plan; another "
              "--seed gives other poses", file=sys.stderr)
    if not p.target_met or len(blind_dirs) < len(p.unobservable) or blocked:
        if not args.json and not blocked:
            print("cellcal plan: the plan misses its target or leaves a direction unobservable",
                  file=sys.stderr)
        return 3
    return 0
