"""The in-process simulated world: robot, reference objects, sensors (seeded, instant)."""
