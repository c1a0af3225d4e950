"""Command-line pieces of the core. Each command module has ``register(subparsers)``.

A command's handler takes the parsed ``argparse.Namespace`` and returns the exit status.
The whole ``cellcal`` command is assembled in ``cellcal.procedures.cli`` (the top layer), so
that the core never imports a driver.
"""
