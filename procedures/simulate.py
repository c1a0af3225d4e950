"""``cellcal simulate``: run the cell's plan in the simulated world, on the same engine and
with the same run files as a calibration, into a new dataset with its ``truth``.

The plan is made as ``cellcal plan`` makes it (from the config's home); the simulated robot and
sensor (``cellcal.drivers.sim``) carry it out through the same protocols as real devices.
``seed`` overrides ``simulation.seed`` (the world's noise). Units: m, rad.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

from cellcal.errors import ConfigError
from cellcal.planning import resolve_home
from cellcal.procedures import run
from cellcal.procedures.drivers_factory import open_sim
from cellcal.procedures.steps import check_devices, run_poses


def simulate(cell, out: str | Path, seed: Optional[int] = None, ui=None) -> tuple[int, int]:
    """Run the plan of ``cell`` in its simulated world into the new dataset ``out``
    (the plan kept beside it). Returns ``(samples, points)`` written."""
    out = Path(out)
    if out.exists():
        raise ConfigError(str(out), None, "already exists: choose another --out or remove it")
    run.check_creatable(out.parent)
    plan = run.make_plan(cell, resolve_home(cell))
    dev = open_sim(cell, seed=seed)
    try:
        engine = run.engine_for(cell, dev, None, ui)
        info = engine.run(check_devices(cell.sensor.timeout_s))
        try:
            writer = run.start_dataset(cell, dev, info, out, plan)
        except OSError as e:        # (the folder was writable a moment ago)
            raise ConfigError(str(out), None, f"cannot create ({e.strerror})") from None
        try:
            observers = [ui.progress(len(plan.poses))] if ui is not None else []
            run.engine_for(cell, dev, writer, ui).run(
                run_poses(plan.home, plan.poses, set(), cell.sensor.timeout_s, "home"),
                observers=observers)
        finally:
            writer.close()
    finally:
        dev.close()
    from cellcal.dataset import read_dataset  # noqa: PLC0415

    ds = read_dataset(out)
    return len(ds.samples), sum(len(s.points) for s in ds.samples)
