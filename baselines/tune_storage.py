"""Where a tuning study lives, and how several workers share one.

Two kinds of storage:

- the default, Optuna's journal file ``tune.journal`` in the output folder: several
  processes on one machine share it through file locks, with no server. (SQLite through
  SQLAlchemy raced on creating its tables when two workers started together.)
- any database URL Optuna's RDBStorage opens, e.g. ``postgresql://user@host/db``, for
  workers on several machines. A worker's trials carry a heartbeat, so the trial of a
  worker that died is marked failed instead of hanging as RUNNING forever.

Workers that start together on a new database race on creating its tables; opening the
storage retries a few times with a random pause before it gives up. Exactly one worker
creates the study (the database's unique study name decides which); only that one
enqueues the paper's gains, so they run once per study however many workers start.
"""
import os
import random
import socket
import time
import warnings
import zlib
from typing import TYPE_CHECKING, Dict, Optional

import numpy as np

if TYPE_CHECKING:  # for the hints only: Optuna is imported where it is used (the tuner's extra)
    import optuna

#: the default study file in --out
JOURNAL = "tune.journal"
#: seconds between a running trial's heartbeats in a database study, and the silence after
#: which another worker marks it failed
HEARTBEAT_S = 60
GRACE_S = 180
#: attempts at opening a database whose tables other workers may be creating right now
OPEN_ATTEMPTS = 6


def local_storage(out_dir: str) -> "optuna.storages.JournalStorage":
    """The default storage: the journal file out_dir/tune.journal."""
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    return JournalStorage(JournalFileBackend(os.path.join(out_dir, JOURNAL)))


def open_database(url: str) -> "optuna.storages.RDBStorage":
    """Optuna's RDBStorage of ``url``, retried while concurrent workers create its tables; a
    ValueError naming the URL if it cannot be opened."""
    import optuna
    from sqlalchemy import exc as sa_exc

    if not isinstance(url, str) or not url:
        raise ValueError(f"storage = {url!r} must be an Optuna storage URL, e.g. postgresql://user@host/db")
    last: Optional[BaseException] = None
    for attempt in range(OPEN_ATTEMPTS):
        try:
            with warnings.catch_warnings():  # heartbeats are marked experimental in Optuna
                warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                return optuna.storages.RDBStorage(url, heartbeat_interval=HEARTBEAT_S, grace_period=GRACE_S)
        except (sa_exc.IntegrityError, sa_exc.ProgrammingError) as exc:  # a table another worker just made
            last = exc
            time.sleep(random.uniform(0.2, 1.0) * (attempt + 1))
        except Exception as exc:  # SQLAlchemy's errors for a bad dialect, host, path or credentials
            last = exc
            break
    raise ValueError(f"storage = {url!r} cannot be opened ({type(last).__name__}: {_first_line(last)}); give a "
                     f"database URL such as sqlite:///tune.db or postgresql://user@host/db") from None


def worker_seed(seed: int) -> int:
    """A sampler seed of this worker's own, from --seed, the host and the process id: workers
    started together on one study would otherwise propose the very same gains (and process
    ids repeat across machines)."""
    host = zlib.crc32(socket.gethostname().encode())
    return int(np.random.SeedSequence([int(seed), host, os.getpid()]).generate_state(1)[0])


def join_study(storage: "optuna.storages.BaseStorage", study_name: str, sampler: "optuna.samplers.BaseSampler",
               first_trial: Dict[str, float]) -> "optuna.Study":
    """The study, created if it is new; the worker that creates it enqueues ``first_trial``."""
    import optuna

    try:
        study = optuna.create_study(study_name=study_name, storage=storage, direction="minimize", sampler=sampler)
    except optuna.exceptions.DuplicatedStudyError:  # another worker (or an earlier run) made it
        return optuna.load_study(study_name=study_name, storage=storage, sampler=sampler)
    study.enqueue_trial(first_trial)
    return study


def read_study(storage: "optuna.storages.BaseStorage", study_name: str) -> "optuna.Study":
    """An existing study with at least one finished trial, else a ValueError naming it."""
    import optuna

    try:
        study = optuna.load_study(study_name=study_name, storage=storage)
    except KeyError:
        raise ValueError(f"study = {study_name!r} does not exist in this storage: run workers with --trials >= 1 "
                         f"first") from None
    if not any(t.state == optuna.trial.TrialState.COMPLETE for t in study.trials):
        raise ValueError(f"study = {study_name!r} has no finished trial yet")
    return study


def _first_line(exc: Optional[BaseException]) -> str:
    return str(exc).strip().splitlines()[0] if exc is not None and str(exc).strip() else ""
