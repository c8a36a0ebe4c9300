"""A heartbeat for studies in an Optuna journal file, which has none of its own.

Optuna's RDB storages beat for a running trial and fail it once it falls silent (a worker killed
outright, a machine lost); its journal storage does not, so such a trial would stay RUNNING for
ever. Here a running trial's worker writes the time into the trial's user attribute BEAT_ATTR
every HEARTBEAT_S (a thread beside the trial's runs), and every start or `--resume` of the study
fails the RUNNING trials whose last beat (or start) is older than STALE_AFTER_S. The clocks of the
machines sharing a journal must agree to well within STALE_AFTER_S.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Iterator

from fosc_mj.experiments.tune.storage import HEARTBEAT_S, STALE_AFTER_S

BEAT_ATTR = "fosc_mj_beat_s"  # the Unix time (s) of the trial's last beat
STALE_ATTR = "fosc_mj_failed_stale"  # set on a trial failed for its silence


def is_journal(storage: object) -> bool:
    from optuna.storages import JournalStorage

    return isinstance(storage, JournalStorage)


@contextlib.contextmanager
def beating(trial, every_s: float = HEARTBEAT_S) -> Iterator[None]:
    """Beat for `trial` while the block runs, where its storage is a journal (else nothing)."""
    if not is_journal(trial.storage):
        yield
        return
    stop = threading.Event()

    def beat() -> None:
        while True:
            with contextlib.suppress(Exception):  # a storage that refuses a write: the trial itself reports it
                trial.storage.set_trial_user_attr(trial._trial_id, BEAT_ATTR, time.time())
            if stop.wait(every_s):
                return

    thread = threading.Thread(target=beat, name=f"fosc-mj-beat-{trial.number}", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()


def fail_stale(study, stale_after_s: float = STALE_AFTER_S, now_s: float | None = None) -> list[int]:
    """Fail the RUNNING trials of a journal `study` silent for more than `stale_after_s`; their
    numbers. A study elsewhere is left to its storage's own heartbeat."""
    from optuna.trial import TrialState

    if not is_journal(study._storage):
        return []
    now_s = time.time() if now_s is None else now_s
    failed = []
    for trial in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        last = trial.user_attrs.get(BEAT_ATTR)
        if not isinstance(last, int | float):
            last = trial.datetime_start.timestamp() if trial.datetime_start else now_s
        if now_s - last > stale_after_s:
            study._storage.set_trial_user_attr(trial._trial_id, STALE_ATTR, True)
            if study._storage.set_trial_state_values(trial._trial_id, TrialState.FAIL):
                failed.append(trial.number)
    return failed
