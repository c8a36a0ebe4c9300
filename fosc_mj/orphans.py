"""Worker processes end with the process that started them.

A pool worker whose parent is killed (kill -9, an OOM kill) is re-parented to init and would
wait, idle, for work that never comes. `exit_with_parent(parent_pid)`, run first in every worker
(a pool's initializer, a worker function's first line), starts a daemon thread that ends the
worker within `POLL_S` of its parent's death. A polling thread rather than Linux's
PR_SET_PDEATHSIG: that fires when the parent's *thread* that started the worker ends, which in a
pool can be a helper thread, and it exists on Linux only.
"""

from __future__ import annotations

import os
import threading
import time

POLL_S = 0.5


def exit_with_parent(parent_pid: int) -> None:
    """End this process (exit status 1, no cleanup: its parent is gone) once `parent_pid` is no
    longer its parent."""
    if os.getppid() != parent_pid:  # the parent died before this worker got here
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(POLL_S)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="fosc-mj-exit-with-parent", daemon=True).start()
