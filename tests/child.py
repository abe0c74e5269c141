"""Child processes that say where they are: the kill-and-resume tests wait for a line the child prints
(and the child then waits on its standard input), never on sleeps, polls or the machine's speed."""

from __future__ import annotations

import subprocess
import threading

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
