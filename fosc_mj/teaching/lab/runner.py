"""The lab's runs, on a thread of their own, away from the server's event loop.

MuJoCo's control callback is one per process, so the runs go one job at a time, every tab's in
turn. A tab whose knobs change again while its job waits keeps only its latest knobs: a burst of
slider events costs that tab at most the job under way and one more. The event loop keeps
serving meanwhile, and Ctrl-C or SIGTERM reaches it at once: the thread is a daemon, so the
process does not wait for the run it leaves behind (`busy` says whether there is one: the
interpreter's own exit would free the engine's memory under it, so `fosc-mj lab` then ends the
process directly).
"""

from __future__ import annotations

import threading
import traceback
from collections.abc import Callable, Hashable
from typing import Any

Job = Callable[[], Any]
Done = Callable[[Any], None]


class Runner:
    """Runs `job()` for each submitted key, in the order the keys were first submitted, and hands
    its value to `done(value)` on the runner's thread. A key submitted again before its job started
    replaces that job (same place in the queue)."""

    def __init__(self) -> None:
        self._pending: dict[Hashable, tuple[Job, Done]] = {}  # insertion order: the queue's
        self._wake = threading.Condition()
        self.busy = False  # a job under way
        self.jobs_run = 0
        self._thread = threading.Thread(target=self._loop, name="fosc-mj-lab-runs", daemon=True)
        self._thread.start()

    def submit(self, key: Hashable, job: Job, done: Done) -> None:
        with self._wake:
            self._pending[key] = (job, done)  # an existing key keeps its place
            self._wake.notify()

    def cancel(self, key: Hashable) -> None:
        """Forget `key`'s waiting job (a closed tab); one under way still finishes."""
        with self._wake:
            self._pending.pop(key, None)

    def idle(self, timeout_s: float) -> bool:
        """Wait until no job waits or runs; whether that happened within `timeout_s`."""
        with self._wake:
            return self._wake.wait_for(lambda: not self._pending and not self.busy, timeout_s)

    def _loop(self) -> None:
        while True:
            with self._wake:
                self._wake.wait_for(lambda: self._pending)
                key = next(iter(self._pending))
                job, done = self._pending.pop(key)
                self.busy = True
            try:
                done(job())
            except Exception:  # a fault of the page's own: in the terminal, and the thread goes on
                traceback.print_exc()
            finally:
                with self._wake:
                    self.busy = False
                    self.jobs_run += 1
                    self._wake.notify_all()
