"""Child processes that say where they are: the kill-and-resume tests wait for a line the child prints
(and the child then waits on its standard input), never on sleeps, polls or the machine's speed."""

from __future__ import annotations

import signal
import subprocess
import sys
import tempfile
import threading
from collections.abc import Sequence

HANG_GUARD_S = 3000  # [s] a child silent for this long has hung; a guard, not a speed check


def wait_for_line(proc: subprocess.Popen, prefix: str, timeout: float = HANG_GUARD_S) -> tuple[str, str]:
    """Read ``proc``'s (text) standard output up to the first line starting with ``prefix``.

    Returns:
      That line ('' if the output ended without one) and everything read before it. A child that has
      printed neither within ``timeout`` seconds is killed and the test fails.
    """
    found: list[str] = []
    before: list[str] = []

    def pump() -> None:
        for line in proc.stdout:
            if line.startswith(prefix):
                found.append(line)
                return
            before.append(line)

    reader = threading.Thread(target=pump, daemon=True)
    reader.start()
    reader.join(timeout)
    if reader.is_alive():
        proc.kill()
        reader.join()
        raise AssertionError(
            f"the child printed no {prefix!r} line in {timeout} s:\n{''.join(before)[-3000:]}"
        )
    return (found[0] if found else ""), "".join(before)


def kill_when_paused(script: str, args: Sequence[str], **popen) -> tuple[str, int, str]:
    """Run ``python -c SCRIPT ARGS`` until it prints a ``paused:`` line, then SIGKILL it while it waits.

    ``popen`` goes to ``subprocess.Popen`` (``env``, ``cwd``). Standard error goes to a temporary file,
    so that a chatty child cannot block on a full pipe before it pauses.

    Returns:
      The ``paused:`` line ('' if the child ended without one), its exit status, and all it printed.
    """
    with tempfile.TemporaryFile("w+") as err:
        proc = subprocess.Popen(
            [sys.executable, "-c", script, *args],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=err, text=True, **popen,
        )  # fmt: skip
        said, out = wait_for_line(proc, "paused:")
        if said:
            proc.send_signal(signal.SIGKILL)
        out += proc.communicate(timeout=HANG_GUARD_S)[0]
        err.seek(0)
        return said, proc.returncode, said + out + err.read()
