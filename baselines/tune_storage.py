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

What keeps a study whole (issue 21):

- **its objective is recorded.** The worker that creates a study stores what its trials
  measure (plant, scenarios, seeds, the package version, the reward, the search box) as the
  study's user attribute ``objective``, one attribute, so a worker joining at the same moment
  sees all of it or none; a worker or reader with another objective is refused, the
  differing fields named with both values (``check_objective``).
- **a torn journal line is set aside, never appended after.** A worker killed or out of disk
  space in the middle of a write leaves a last line without its newline; Optuna skips it, but
  the next worker's line would be glued to it and every reader would fail from then on. The
  journal's backend (``SafeJournalFileBackend``) undoes its own failed write (the file cut
  back to where it was) and, under the journal's lock, moves a torn tail into
  ``tune.journal.torn-*`` beside it before it appends; opening a journal repairs the same,
  and also a torn line that an earlier version already glued a whole entry to (the entry is
  kept, the torn bytes set aside). Anything else unreadable is refused, naming the file and
  line: nothing completed is lost.
- **a dead worker's trial is failed on a journal too.** Each trial records its worker (host,
  boot, pid namespace, pid, the process's start time) as the trial's user attribute ``worker``; a worker
  that joins, and every worker before each trial, marks failed the RUNNING trials whose
  worker on this host is gone (the database's heartbeat does it across machines after
  GRACE_S; Optuna's journal has no heartbeat). An enqueued trial (the paper's gains) that
  died is enqueued again.
- **no password is written or printed.** ``redact`` hides a URL's password
  (``postgresql://user:***@host/db``) in tuned_gains.json and in every message.
"""
import datetime
import json
import os
import random
import re
import socket
import sys
import time
import warnings
import zlib
from typing import TYPE_CHECKING, Any, Dict, Iterator, List, Optional

import numpy as np

from contour_gym.output_folder import write_file_whole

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
#: the study's user attribute holding its objective, and the trial's naming its worker
OBJECTIVE_ATTR = "objective"
WORKER_ATTR = "worker"
#: seconds a worker joining a new study waits for its creator to record the objective
OBJECTIVE_WAIT_S = 20.0


def say(message: str) -> None:
    """A note to the user on stderr (a repair, a failed dead trial)."""
    print(f"contour-gym tune-gains: {message}", file=sys.stderr, flush=True)


# --- passwords --------------------------------------------------------------------------

_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*://")
_QUERY_PASSWORD = re.compile(r"([?&](?:password|passwd|pwd)=)([^&#]*)", re.IGNORECASE)


def _userinfo_password(url: str):
    """(start, end) of the password in ``scheme://user:password@host...``, None if none. The
    password runs to the URL's last '@' (an unencoded '@' or '/' in it stays hidden; at worst
    more than the password is hidden, never less)."""
    m = _SCHEME.match(url)
    if not m:
        return None
    at = url.rfind("@", m.end())
    colon = url.find(":", m.end(), at) if at >= 0 else -1
    return (colon + 1, at) if colon >= 0 and at > colon + 1 else None


def url_password(url: Any) -> Optional[str]:
    """The password of a storage URL (in its user part, else a password= query field), None if none."""
    if not isinstance(url, str):
        return None
    span = _userinfo_password(url)
    if span:
        return url[span[0]:span[1]]
    m = _QUERY_PASSWORD.search(url)
    return m.group(2) if m and m.group(2) else None


def redact(url: Any) -> str:
    """The URL with its password (if any) shown as ***; anything else as repr would show it."""
    if not isinstance(url, str):
        return repr(url)
    span = _userinfo_password(url)
    if span:
        url = url[:span[0]] + "***" + url[span[1]:]
    return _QUERY_PASSWORD.sub(lambda m: m.group(1) + "***", url)


def scrub(text: str, url: Any) -> str:
    """``text`` with the URL's passwords (as typed and URL-decoded) replaced by ***."""
    from urllib.parse import unquote

    secrets = set()
    if isinstance(url, str):
        span = _userinfo_password(url)
        if span:
            secrets.add(url[span[0]:span[1]])
        secrets.update(m.group(2) for m in _QUERY_PASSWORD.finditer(url) if m.group(2))
    for secret in sorted(secrets | {unquote(s) for s in secrets}, key=len, reverse=True):
        if secret:
            text = text.replace(secret, "***")
    return text


# --- the journal ------------------------------------------------------------------------

def _journal_lock(path: str):
    from optuna.storages.journal import JournalFileSymlinkLock

    return JournalFileSymlinkLock(path)  # the lock Optuna's JournalFileBackend takes by default


def _set_aside(path: str, pieces: List[bytes]) -> str:
    """Write the torn pieces to a new file beside the journal; its path. An OSError (a full
    disk) becomes a ValueError naming the journal: nothing is changed then."""
    stamp = datetime.datetime.now().strftime("%Y%m%dT%H%M%S")
    aside = f"{path}.torn-{stamp}-{os.getpid()}"
    try:
        with open(aside, "xb") as fh:
            fh.write(b"\n".join(pieces) + b"\n")
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as exc:
        if os.path.exists(aside):
            os.remove(aside)
        raise ValueError(f"the journal {path} ends in a torn line (a write cut short: a full disk or a killed "
                         f"worker), and it cannot be set aside in {aside} ({exc.strerror or exc}); free some space "
                         f"and run again: the journal is left as it is, nothing completed is lost") from None
    return aside


def _entry(line: bytes) -> Optional[dict]:
    try:
        log = json.loads(line)
    except (ValueError, UnicodeDecodeError):
        return None
    return log if isinstance(log, dict) and "op_code" in log else None


def repair_journal(path: str) -> Optional[str]:
    """Repair the journal's torn lines under its lock, each set aside in a file beside it; a
    message saying what was done, None if the journal was whole. A torn last line (no newline)
    is cut off; a line that is a torn line with a whole entry glued on (as an earlier version's
    next worker left it) keeps the entry. A ValueError naming the file and the line for any
    other unreadable line (the journal is left as it is)."""
    from optuna.storages.journal._file import get_lock_file

    if not os.path.isfile(path) or os.path.getsize(path) == 0:
        return None
    with get_lock_file(_journal_lock(path)):
        with open(path, "rb") as fh:
            data = fh.read()
        lines = data.split(b"\n")
        tail = lines.pop()  # b"" when the journal ends in a newline
        kept: List[bytes] = []
        aside: List[bytes] = []
        for number, line in enumerate(lines, start=1):
            if _entry(line) is not None:
                kept.append(line)
                continue
            start = line.rfind(b'{"op_code"')
            if start > 0 and _entry(line[start:]) is not None:
                aside.append(line[:start])
                kept.append(line[start:])
                continue
            raise ValueError(f"the journal {path} has an unreadable line {number} ({line[:80]!r}...), not a torn "
                             f"write this can repair; move the file aside (its other lines are Optuna journal "
                             f"entries, one JSON object a line) or start another --out")
        if tail:
            aside.append(tail)
        if not aside:
            return None
        where = _set_aside(path, aside)
        if len(aside) == (1 if tail else 0):  # only the tail was torn: cut it off
            os.truncate(path, len(data) - len(tail))
        else:
            write_file_whole(path, b"".join(line + b"\n" for line in kept))
    return (f"the journal {path} had {len(aside)} torn line(s) (a write cut short: a full disk or a killed "
            f"worker); set aside in {where}, the {len(kept)} whole entries kept")


def _set_aside_torn_tail(path: str) -> None:
    """Under the journal's lock: if its last line is torn, move it aside and cut it off."""
    try:
        size = os.path.getsize(path)
    except OSError:
        return
    if size == 0:
        return
    with open(path, "rb") as fh:
        fh.seek(size - 1)
        if fh.read(1) == b"\n":
            return
        chunk, start = b"", size
        while start > 0 and b"\n" not in chunk:
            step = min(65536, start)
            start -= step
            fh.seek(start)
            chunk = fh.read(step) + chunk
    cut = start + chunk.rfind(b"\n") + 1 if b"\n" in chunk else 0
    with open(path, "rb") as fh:
        fh.seek(cut)
        tail = fh.read()
    where = _set_aside(path, [tail])
    os.truncate(path, cut)
    say(f"the journal {path} ended in a torn line (a write cut short: a full disk or a killed worker); "
        f"set aside in {where}, the whole entries before it kept")


class JournalWriteError(ValueError):
    """A journal write that failed (a full disk): the journal was cut back to its whole entries."""


def _no_traceback_for_journal_writes(record) -> bool:
    """A logging filter: Optuna's warning of a trial failed by a JournalWriteError keeps its
    one line, without the traceback (the error itself follows as the command's message)."""
    if record.exc_info and isinstance(record.exc_info[1], JournalWriteError):
        record.exc_info, record.exc_text = None, None
    return True


def _journal_backend_class():
    import logging

    optimize_log = logging.getLogger("optuna.study._optimize")
    if _no_traceback_for_journal_writes not in optimize_log.filters:
        optimize_log.addFilter(_no_traceback_for_journal_writes)
    from optuna.storages.journal import JournalFileBackend
    from optuna.storages.journal._file import get_lock_file

    class SafeJournalFileBackend(JournalFileBackend):
        """Optuna's journal file, whose appends never follow a torn line: a failed write is cut
        back off, a torn tail left by a killed worker is set aside first; a reader's error on a
        damaged line names the file."""

        def append_logs(self, logs: List[Dict[str, Any]]) -> None:
            text = "\n".join(json.dumps(log, separators=(",", ":")) for log in logs) + "\n"
            with get_lock_file(self._lock):
                _set_aside_torn_tail(self._file_path)
                size = os.path.getsize(self._file_path)
                try:
                    with open(self._file_path, "ab") as fh:
                        fh.write(text.encode("utf-8"))
                        fh.flush()
                        os.fsync(fh.fileno())
                except OSError as exc:
                    try:  # undo the part that was written: the journal stays whole
                        os.truncate(self._file_path, size)
                    except OSError:
                        pass
                    raise JournalWriteError(f"cannot write to the journal {self._file_path} ({exc.strerror or exc}): "
                                     f"the running trial is lost, the completed ones are kept; free some space "
                                     f"and run again") from None

        def read_logs(self, log_number_from: int) -> Iterator[Dict[str, Any]]:
            try:
                yield from super().read_logs(log_number_from)
            except ValueError as exc:  # json.JSONDecodeError included
                raise ValueError(f"the journal {self._file_path} has a damaged line ({exc}); run tune-gains on "
                                 f"it again to repair a torn write (set aside beside it)") from None

    return SafeJournalFileBackend


def local_storage(out_dir: str, repair: bool = True) -> "optuna.storages.JournalStorage":
    """The default storage: the journal file out_dir/tune.journal, repaired first (a message
    on stderr if it had a torn line)."""
    from optuna.storages import JournalStorage

    path = os.path.join(out_dir, JOURNAL)
    if repair:
        message = repair_journal(path)
        if message:
            say(message)
    return JournalStorage(_journal_backend_class()(path))


# --- databases --------------------------------------------------------------------------

def open_database(url: str) -> "optuna.storages.RDBStorage":
    """Optuna's RDBStorage of ``url``, retried while concurrent workers create its tables; a
    ValueError naming the URL (its password hidden) if it cannot be opened."""
    import optuna
    from sqlalchemy import exc as sa_exc

    if not isinstance(url, str) or not url:
        raise ValueError(f"storage = {redact(url)} must be an Optuna storage URL, e.g. postgresql://user@host/db")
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
    raise ValueError(f"storage = {redact(url)!r} cannot be opened ({type(last).__name__}: "
                     f"{scrub(_first_line(last), url)}); give a database URL such as sqlite:///tune.db or "
                     f"postgresql://user@host/db") from None


def worker_seed(seed: int) -> int:
    """A sampler seed of this worker's own, from --seed, the host and the process id: workers
    started together on one study would otherwise propose the very same gains (and process
    ids repeat across machines)."""
    host = zlib.crc32(socket.gethostname().encode())
    return int(np.random.SeedSequence([int(seed), host, os.getpid()]).generate_state(1)[0])


# --- the study's objective --------------------------------------------------------------

def _flat(record: Any, prefix: str = "") -> Dict[str, Any]:
    if not isinstance(record, dict):
        return {prefix or "objective": record}
    out: Dict[str, Any] = {}
    for key, value in record.items():
        name = f"{prefix}.{key}" if prefix else str(key)
        out.update(_flat(value, name) if isinstance(value, dict) else {name: value})
    return out


def _differences(recorded: Dict[str, Any], wanted: Dict[str, Any]) -> List[str]:
    """'field = A in the study, B here' for each field (nested ones dotted) that differs."""
    recorded, wanted = _flat(recorded), _flat(wanted)
    out = []
    for key in sorted(set(recorded) | set(wanted)):
        a, b = recorded.get(key, "(not recorded)"), wanted.get(key, "(not recorded)")
        if a != b:
            out.append(f"{key} = {json.dumps(a)} in the study, {json.dumps(b)} here")
    return out


def check_objective(study: "optuna.Study", objective: Dict[str, Any], reading: bool = False,
                    wait_s: float = OBJECTIVE_WAIT_S) -> None:
    """Refuse (ValueError) a study whose recorded objective differs from ``objective``, naming
    every differing field with both values. A study that records none: a worker waits for a
    creator that is about to record it (a new study with no trial yet), then is refused; a
    reader is warned that the figures follow its own arguments."""
    deadline = time.monotonic() + wait_s
    while True:
        recorded = study.user_attrs.get(OBJECTIVE_ATTR)
        if recorded is not None or study.trials or time.monotonic() > deadline:
            break
        time.sleep(0.25)
    name = study.study_name
    if recorded is None:
        if reading:
            say(f"study = {name!r} records no objective (an earlier version made it): its figures are computed "
                f"for --plant {objective['plant']} --scenarios {objective['scenarios']} as given, which may not be "
                f"what its trials measured")
            return
        raise ValueError(f"study = {name!r} records no objective (an earlier version made it), so the plant and "
                         f"scenarios its trials measured are unknown and new trials could not be compared with "
                         f"them: start another --study (or --out), or read it back with --trials 0")
    diff = _differences(recorded, objective)
    if diff:
        raise ValueError(f"study = {name!r} measures another objective than this worker's: " + "; ".join(diff)
                         + ". Give the study's values (e.g. --plant, --scenarios), or another --study for the new "
                         "objective: trials of two objectives in one study would be compared as one")


def join_study(storage: "optuna.storages.BaseStorage", study_name: str, sampler: "optuna.samplers.BaseSampler",
               first_trial: Dict[str, float], objective: Dict[str, Any]) -> "optuna.Study":
    """The study, created if it is new with ``objective`` recorded; the worker that creates it
    enqueues ``first_trial``. A study of another objective is refused (check_objective)."""
    import optuna

    try:
        study = optuna.create_study(study_name=study_name, storage=storage, direction="minimize", sampler=sampler)
    except optuna.exceptions.DuplicatedStudyError:  # another worker (or an earlier run) made it
        study = optuna.load_study(study_name=study_name, storage=storage, sampler=sampler)
        check_objective(study, objective)
        fail_dead_trials(study)
        return study
    study.set_user_attr(OBJECTIVE_ATTR, objective)  # one attribute: a joining worker sees all or none of it
    study.enqueue_trial(first_trial)
    return study


def read_study(storage: "optuna.storages.BaseStorage", study_name: str,
               objective: Optional[Dict[str, Any]] = None) -> "optuna.Study":
    """An existing study with at least one finished trial (of ``objective``, when given),
    else a ValueError naming it."""
    import optuna

    try:
        study = optuna.load_study(study_name=study_name, storage=storage)
    except KeyError:
        raise ValueError(f"study = {study_name!r} does not exist in this storage: run workers with --trials >= 1 "
                         f"first") from None
    if objective is not None:
        check_objective(study, objective, reading=True, wait_s=0.0)
    fail_dead_trials(study)
    if not any(t.state == optuna.trial.TrialState.COMPLETE for t in study.trials):
        raise ValueError(f"study = {study_name!r} has no finished trial yet")
    return study


# --- workers and their trials -----------------------------------------------------------

def _boot_id() -> Optional[str]:
    try:
        with open("/proc/sys/kernel/random/boot_id") as fh:
            return fh.read().strip()
    except OSError:
        return None


def _process_start(pid: int) -> Optional[int]:
    """The process's start time (clock ticks since boot, Linux), None where unknown."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        return int(fields[19])
    except (OSError, IndexError, ValueError):
        return None


def _process_state(pid: int) -> Optional[str]:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return None


def _pid_namespace() -> Optional[str]:
    try:
        return os.readlink("/proc/self/ns/pid")  # containers on one machine share the boot id, not this
    except OSError:
        return None


def worker_identity() -> Dict[str, Any]:
    """What names this process across machines, containers and reboots: host, boot, pid
    namespace, pid, start time."""
    pid = os.getpid()
    return {"host": socket.gethostname(), "boot_id": _boot_id(), "pid_ns": _pid_namespace(), "pid": pid,
            "start": _process_start(pid)}


def worker_gone(worker: Dict[str, Any]) -> bool:
    """Whether the worker a trial records is known to be dead: it ran on this host since its
    last boot and its pid is gone, a zombie, or another process's (started at another time)."""
    me = worker_identity()
    if not isinstance(worker, dict) or any(worker.get(k) != me[k] for k in ("host", "boot_id", "pid_ns")):
        return False  # another machine's, container's or boot's, whose pids say nothing here: not ours to judge
    pid = worker.get("pid")
    if isinstance(pid, bool) or not isinstance(pid, int) or pid <= 0:
        return False
    if pid == me["pid"]:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        pass  # alive, another user's
    if _process_state(pid) == "Z":
        return True
    start = worker.get("start")
    return start is not None and _process_start(pid) not in (None, start)


def fail_dead_trials(study: "optuna.Study") -> List[int]:
    """Mark failed the study's RUNNING trials whose worker on this host is gone (a message for
    each); an enqueued trial among them is enqueued again. The numbers of the trials failed."""
    import optuna
    from optuna.trial import TrialState

    failed = []
    for trial in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        worker = trial.user_attrs.get(WORKER_ATTR)
        if not worker_gone(worker):
            continue
        try:
            study._storage.set_trial_state_values(trial._trial_id, TrialState.FAIL)
        except optuna.exceptions.UpdateFinishedTrialError:
            continue  # finished meanwhile (another worker failed it first)
        failed.append(trial.number)
        fixed = trial.system_attrs.get("fixed_params")
        say(f"trial {trial.number} of study {study.study_name!r} was RUNNING in worker pid {worker['pid']} on "
            f"{worker['host']}, which is gone: marked failed" + (", its enqueued gains enqueued again" if fixed else ""))
        if fixed:
            study.enqueue_trial(fixed)
    return failed


def _first_line(exc: Optional[BaseException]) -> str:
    return str(exc).strip().splitlines()[0] if exc is not None and str(exc).strip() else ""
