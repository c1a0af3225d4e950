"""Keep what client libraries print on their own (ur_rtde's C++ writes lines such as
"RTDEControlInterface: RTDE control script is not running!" straight to the process's stdout
and stderr) off a person's terminal: ``quiet_client_output()`` points file descriptors 1 and 2
at a pipe whose lines go to the ``cellcal.client`` logger (debug level), while Python's
``sys.stdout`` / ``sys.stderr`` keep writing to the terminal. cellcal's own messages say what
happened, in one line.

Only when stderr is a terminal (a person is watching); pipelines and tests are left as they
are. ``CELLCAL_CLIENT_OUTPUT=show`` turns it off.
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
import threading


def _pump(fd: int) -> None:
    import logging  # noqa: PLC0415  (only when a terminal is watched: a cheap start)

    log = logging.getLogger("cellcal.client")
    with os.fdopen(fd, "rb", buffering=0) as f:
        buf = b""
        while True:
            chunk = f.read(4096)
            if not chunk:
                break
            buf += chunk
            *lines, buf = buf.split(b"\n")
            for line in lines:
                if line.strip():
                    log.debug("%s", line.decode(errors="replace").rstrip())
        if buf.strip():
            log.debug("%s", buf.decode(errors="replace").rstrip())


@contextlib.contextmanager
def quiet_client_output():
    try:
        active = os.isatty(2) and os.environ.get("CELLCAL_CLIENT_OUTPUT") != "show"
    except (OSError, ValueError):
        active = False
    if not active:
        yield
        return
    for s in (sys.stdout, sys.stderr):
        s.flush()
    saved = os.dup(1), os.dup(2)
    r, w = os.pipe()
    pump = threading.Thread(target=_pump, args=(r,), name="client output", daemon=True)
    pump.start()
    old_streams = sys.stdout, sys.stderr
    os.dup2(w, 1)
    os.dup2(w, 2)
    os.close(w)
    sys.stdout = io.TextIOWrapper(os.fdopen(os.dup(saved[0]), "wb", buffering=0),
                                  line_buffering=True, write_through=True)
    sys.stderr = io.TextIOWrapper(os.fdopen(os.dup(saved[1]), "wb", buffering=0),
                                  line_buffering=True, write_through=True)
    try:
        yield
    finally:
        for s in (sys.stdout, sys.stderr):
            try:
                s.flush()
            except (OSError, ValueError):
                pass
        quiet_out, quiet_err = sys.stdout, sys.stderr
        sys.stdout, sys.stderr = old_streams
        os.dup2(saved[0], 1)    # the pipe's last writers are gone: the pump ends
        os.dup2(saved[1], 2)
        for fd in saved:
            os.close(fd)
        quiet_out.close()
        quiet_err.close()
        pump.join(timeout=1.0)
