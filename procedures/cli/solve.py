"""``cellcal solve FILE [--json] [--method gls|roebrock2006] [--global-start] [--weights W]``.

Exit status: 0 converged and determined; 3 converged with an unobservable direction; 4
ambiguous (two distinct solutions fit about equally well, both named); 5 mostly clutter (too
large a share of the points is not on the reference, or no pose shows it); 2 a file it cannot
read; 1 any other failure (not converged). ``docs/format.md`` lists the result's fields.
"""

from __future__ import annotations


def register(subparsers) -> None:
    p = subparsers.add_parser("solve", help="solve a dataset for the sensor pose and reference")
    p.add_argument("file", help="dataset (JSON Lines, cellcal-dataset version 1)")
    p.add_argument("--json", action="store_true", help="print the spec's result object")
    p.add_argument("--method", default="gls", help="gls (default) or the seed paper's "
                                                   "roebrock2006")
    p.add_argument("--global-start", action="store_true",
                   help="search all orientations even when the first guess fits")
    p.add_argument("--weights", choices=("auto", "model", "plain"), default="auto",
                   help="auto (default): the per-pose noise model or plain per-point weights, "
                        "whichever predicts held-out poses better")
    p.set_defaults(handler=run, quick_exit=True)


def print_added(result, console=None) -> None:
    """The issue-10 figures for people (a ``SolveResult``) beside the one-sigma table: the
    held-out prediction, the rejected share, warnings."""
    from cellcal.formatting import new_console  # noqa: PLC0415

    console = console or new_console()
    if result.method != "gls" or not result.converged:
        return
    pe = result.prediction_error
    if pe:
        parts = [f"{name} {pe[key] * 1e3:.4f} mm" for name, key in
                 (("per-pose noise model", "model_m"), ("plain per-point weights", "plain_m"),
                  ("the given noise", "given_m")) if pe.get(key) is not None]
        gap = ""
        if pe.get("model_minus_plain_se_m") is not None:
            gap = (f" (difference {pe['model_minus_plain_m'] * 1e3:+.4f} ± "
                   f"{pe['model_minus_plain_se_m'] * 1e3:.4f} mm)")
        console.print(f"Held-out poses predicted (leave-one-pose-out rms): {', '.join(parts)}"
                      f"{gap}; weights used: {result.weights}")
    console.print(f"Points rejected: {result.rejected_share:.1%} "
                  f"({result.rejected_segmentation} by the per-pose shape search)")
    for w in result.warnings:
        console.print(f"[bold yellow]warning:[/] {w}")
    if result.ambiguous:
        console.print(f"[bold red]{result.ambiguous}[/]")


def run(args) -> int:
    import json  # noqa: PLC0415
    import sys  # noqa: PLC0415

    from cellcal.dataset import read_dataset  # noqa: PLC0415
    from cellcal.errors import DatasetError, UsageError  # noqa: PLC0415
    from cellcal.solver import METHODS, solve  # noqa: PLC0415

    if args.method not in METHODS:
        raise UsageError(f"--method {args.method}: one of {', '.join(METHODS)}")
    ds = read_dataset(args.file)
    for w in ds.warnings:
        print(f"cellcal solve: warning: {w}", file=sys.stderr)
    if not any(len(s.points) for s in ds.samples):
        n = len(ds.samples)
        raise DatasetError(ds.path, n + 1 if n else 2, "points",
                           f"{'no samples' if not n else f'none of the {n} samples has a point'}"
                           ": too few poses to determine anything")
    result = solve(ds, method=args.method, global_start=args.global_start or None,
                   weights=getattr(args, "weights", "auto"))
    if args.json:
        print(json.dumps(result.to_spec_dict()))
        for w in result.warnings:      # people read the warnings in the output otherwise
            print(f"cellcal solve: warning: {w}", file=sys.stderr)
        if result.ambiguous:
            print(f"cellcal solve: {result.ambiguous}", file=sys.stderr)
        if not result.converged:
            print(f"cellcal solve: {result.message}", file=sys.stderr)
        elif result.failure:
            print(f"cellcal solve: {result.failure}", file=sys.stderr)
    elif result.clutter or result.failure:      # no numbers that cannot be trusted
        from cellcal.formatting import new_console  # noqa: PLC0415
        console = new_console()
        verdict = result.clutter or result.failure
        console.print(f"[bold red]{verdict}[/]")
        for w in result.warnings:
            if w != verdict:
                console.print(f"[bold yellow]warning:[/] {w}")
    else:
        from cellcal.formatting import print_result  # noqa: PLC0415
        print_result(result, ds.header.mount)
        print_added(result)
    return result.exit_code
