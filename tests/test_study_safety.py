"""Tuner studies that cannot be mixed or lost (issue 21, part 3), each finding as a test:

- a study records its objective, and a worker or reader with another is refused (also two
  workers of two objectives started together on one new study: exactly one runs);
- the result file is per study and never replaced by another study's;
- a journal with a torn last line (a full disk, a killed worker) is repaired with a message
  and nothing completed is lost, by the next worker and by a reader; a real full disk (a
  tiny tmpfs, where the machine lets us mount one) leaves a whole journal;
- a storage URL's password is never written or printed;
- a SIGKILLed worker's RUNNING trial is marked failed by the next worker on a journal.

Studies are tiny (one scenario, a trial well under a second).
"""
import errno
import json
import os
import signal
import subprocess
import sys
import time

import pytest

optuna = pytest.importorskip("optuna")

from baselines import tune_storage  # noqa: E402
from baselines.tune import DEFAULT_STUDY, result_file, tune  # noqa: E402
from baselines.tune_storage import JOURNAL, local_storage, redact, scrub, url_password, worker_gone  # noqa: E402

GAINS = ("gamma", "a", "b", "kappa", "mu")
COMPLETE = optuna.trial.TrialState.COMPLETE


def _cli(*args, timeout=600):
    cmd = [sys.executable, "-m", "contour_gym", "tune-gains", "--no-progress", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


def _start(*args):
    cmd = [sys.executable, "-m", "contour_gym", "tune-gains", "--no-progress", *args]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _study(out, name=DEFAULT_STUDY):
    return optuna.load_study(study_name=name, storage=local_storage(str(out), repair=False))


def _complete(study):
    return sorted(t.number for t in study.trials if t.state == COMPLETE)


# --- the objective ----------------------------------------------------------------------

def test_a_worker_or_reader_with_another_objective_is_refused_naming_the_fields(tmp_path):
    out = str(tmp_path / "t")
    tune(2, out_dir=out, n_scenarios=1)
    recorded = _study(out).user_attrs["objective"]
    assert (recorded["plant"], recorded["scenarios"], recorded["scenario_seed"]) == ("bench", 1, 2024)
    assert {"version", "reward", "search_box", "noise_seed"} <= set(recorded)
    before = open(os.path.join(out, "tuned_gains.json")).read()
    with pytest.raises(ValueError) as refused:
        tune(1, out_dir=out, n_scenarios=2, plant="ideal")
    message = str(refused.value)
    assert 'plant = "bench" in the study, "ideal" here' in message
    assert "scenarios = 1 in the study, 2 here" in message
    with pytest.raises(ValueError, match='plant = "bench" in the study, "lab" here'):
        tune(0, out_dir=out, n_scenarios=1, plant="lab")  # a reader too: its figures would be of another plant
    assert len(_study(out).trials) == 2  # nothing ran
    assert open(os.path.join(out, "tuned_gains.json")).read() == before
    again = tune(1, out_dir=out, n_scenarios=1)  # the study's own objective joins
    assert again["trials"] == 3 and again["study_objective"] == recorded


def test_a_changed_reward_or_version_is_named_field_by_field(tmp_path, monkeypatch):
    import contour_gym

    out = str(tmp_path / "t")
    tune(1, out_dir=out, n_scenarios=1)
    monkeypatch.setattr(contour_gym, "__version__", "9.9.9")
    with pytest.raises(ValueError, match=r'version = "[^"]+" in the study, "9.9.9" here'):
        tune(1, out_dir=out, n_scenarios=1)


def test_a_study_without_a_recorded_objective_is_refused_for_workers(tmp_path):
    out = tmp_path / "old"
    out.mkdir()
    study = optuna.create_study(study_name=DEFAULT_STUDY, storage=local_storage(str(out)))
    study.add_trial(optuna.trial.create_trial(params={g: 0.0 for g in GAINS}, value=1.0, distributions={
        g: optuna.distributions.FloatDistribution(-1.0, 1.0) for g in GAINS}))
    with pytest.raises(ValueError, match="records no objective"):
        tune(1, out_dir=str(out), n_scenarios=1)


def test_two_workers_of_two_objectives_started_together_one_runs_one_is_refused(tmp_path):
    out = str(tmp_path / "t")
    procs = [_start("--trials", "2", "--scenarios", "1", "--plant", plant, "--out", out) for plant in ("bench", "ideal")]
    results = [p.communicate(timeout=600) for p in procs]
    codes = sorted(p.returncode for p in procs)
    assert codes == [0, 2], [err[-1500:] for _, err in results]
    refused = next(err for p, (_, err) in zip(procs, results) if p.returncode == 2)
    assert "measures another objective" in refused and "Traceback" not in refused
    study = _study(out)
    plant = study.user_attrs["objective"]["plant"]
    assert len(_complete(study)) == len(study.trials) == 2
    assert json.load(open(os.path.join(out, "tuned_gains.json")))["plant"] == plant


# --- one result file per study ----------------------------------------------------------

def test_each_study_has_its_own_result_file_and_never_replaces_another(tmp_path):
    out = str(tmp_path / "t")
    tune(3, out_dir=out, n_scenarios=1)
    default = open(os.path.join(out, "tuned_gains.json")).read()
    other = tune(1, out_dir=out, n_scenarios=1, study_name="other")
    assert result_file("other") == "tuned_gains_other.json"
    assert open(os.path.join(out, "tuned_gains.json")).read() == default  # the 3-trial result stays
    saved = json.load(open(os.path.join(out, "tuned_gains_other.json")))
    assert saved["study_name"] == "other" and saved["trials"] == other["trials"] == 1
    assert json.loads(default)["trials"] == 3


def test_a_result_file_of_the_same_name_from_another_storage_is_refused(tmp_path):
    out = tmp_path / "t"
    out.mkdir()
    planted = {"study_name": DEFAULT_STUDY, "storage": "postgresql://tuner@db.example.org/contour_gym", "trials": 87}
    (out / "tuned_gains.json").write_text(json.dumps(planted))
    with pytest.raises(ValueError, match="never replaced") as refused:
        tune(1, out_dir=str(out), n_scenarios=1)
    assert "postgresql://tuner@db.example.org/contour_gym" in str(refused.value)
    assert json.loads((out / "tuned_gains.json").read_text()) == planted
    assert not (out / JOURNAL).exists()  # refused before the study was touched


def test_an_out_that_is_a_file_is_refused(tmp_path):
    out = tmp_path / "t"
    out.write_text("mine")
    with pytest.raises(ValueError, match=r"out = .* is a file; name a folder"):
        tune(1, out_dir=str(out), n_scenarios=1)
    assert out.read_text() == "mine"


def test_an_earlier_versions_result_with_a_password_is_refused_without_printing_it(tmp_path):
    out = tmp_path / "t"
    out.mkdir()
    (out / "tuned_gains.json").write_text(json.dumps({"study_name": DEFAULT_STUDY,
                                                      "storage": "postgresql://u:secret@db.example.org/x"}))
    with pytest.raises(ValueError) as refused:
        tune(1, out_dir=str(out), n_scenarios=1)
    assert "postgresql://u:***@db.example.org/x" in str(refused.value) and "secret" not in str(refused.value)


@pytest.mark.parametrize("name", ["", "a/b", "../x", ".hidden", "x" * 101, "with space", "name\n"])
def test_a_study_name_that_cannot_name_a_file_is_refused(tmp_path, name):
    with pytest.raises(ValueError, match=r"study = .* must be 1 to 100 characters of letters, digits"):
        tune(1, out_dir=str(tmp_path / "t"), n_scenarios=1, study_name=name)
    assert os.listdir(tmp_path) == []


# --- torn journal lines -----------------------------------------------------------------

def _tear(journal, glue=None):
    """Append the first half of a copy of the journal's last line (no newline), as a write cut
    short leaves it; ``glue``: then a whole entry, as an earlier version's next worker did."""
    data = open(journal, "rb").read()
    last = data.rstrip(b"\n").rsplit(b"\n", 1)[-1]
    torn = last[: len(last) // 2]
    with open(journal, "ab") as fh:
        fh.write(torn)
        if glue is not None:
            fh.write(json.dumps(glue, separators=(",", ":")).encode() + b"\n")
    return torn


def test_a_torn_last_line_is_set_aside_and_the_next_worker_and_a_reader_lose_nothing(tmp_path):
    out = tmp_path / "t"
    tune(3, out_dir=str(out), n_scenarios=1)
    journal = out / JOURNAL
    whole = journal.read_bytes()
    done = _complete(_study(out))
    torn = _tear(journal)

    reader = _cli("--trials", "0", "--scenarios", "1", "--out", str(out))  # a reader first: it works and says so
    assert reader.returncode == 0, reader.stderr[-2000:]
    assert "torn line" in reader.stderr and "set aside in" in reader.stderr
    assert journal.read_bytes() == whole  # cut back to the whole entries
    aside = [p for p in os.listdir(out) if p.startswith(JOURNAL + ".torn-")]
    assert len(aside) == 1 and (out / aside[0]).read_bytes() == torn + b"\n"
    assert json.loads(reader.stdout)["trials"] == 3

    _tear(journal)  # torn again: now the next worker repairs it before appending
    worker = _cli("--trials", "2", "--scenarios", "1", "--out", str(out))
    assert worker.returncode == 0, worker.stderr[-2000:]
    assert "torn line" in worker.stderr
    study = _study(out)  # Optuna's own reader, no repair: the journal is whole
    assert set(done) <= set(_complete(study)) and len(_complete(study)) == 5
    assert all(line and json.loads(line) for line in journal.read_bytes().split(b"\n")[:-1])
    assert len([p for p in os.listdir(out) if p.startswith(JOURNAL + ".torn-")]) == 2


def test_two_workers_started_together_on_a_torn_journal_repair_it_once(tmp_path):
    out = tmp_path / "t"
    tune(2, out_dir=str(out), n_scenarios=1)
    torn = _tear(out / JOURNAL)
    procs = [_start("--trials", "2", "--scenarios", "1", "--out", str(out)) for _ in range(2)]
    results = [p.communicate(timeout=600) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], [err[-1500:] for _, err in results]
    assert sum("torn line" in err for _, err in results) == 1
    aside = [p for p in os.listdir(out) if p.startswith(JOURNAL + ".torn-")]
    assert len(aside) == 1 and (out / aside[0]).read_bytes() == torn + b"\n"
    study = _study(out)
    assert len(_complete(study)) == len(study.trials) == 6


def test_a_torn_line_with_an_entry_glued_on_keeps_the_entry(tmp_path):
    """What main left: the next worker's line glued to the torn one, every reader failing with
    'Expecting ... delimiter' and no file named. Repaired: the glued entry kept."""
    out = tmp_path / "t"
    tune(2, out_dir=str(out), n_scenarios=1)
    journal = out / JOURNAL
    glue = {"op_code": 2, "worker_id": "w-glued", "study_id": 0, "user_attr": {"note": "kept"}}
    _tear(journal, glue)
    with open(journal, "ab") as fh:  # and a line after it: now Optuna's reader fails on the glued one
        fh.write(json.dumps({**glue, "user_attr": {"after": "kept too"}}, separators=(",", ":")).encode() + b"\n")
    with pytest.raises(ValueError, match="delimiter|Expecting"):  # Optuna itself cannot read it
        optuna.load_study(study_name=DEFAULT_STUDY, storage=optuna.storages.JournalStorage(
            optuna.storages.journal.JournalFileBackend(str(journal))))
    reader = _cli("--trials", "0", "--scenarios", "1", "--out", str(out))
    assert reader.returncode == 0, reader.stderr[-2000:]
    assert "1 torn line(s)" in reader.stderr
    study = _study(out)
    assert study.user_attrs["note"] == "kept" and study.user_attrs["after"] == "kept too"
    assert len(_complete(study)) == 2


def test_other_damage_is_refused_naming_the_file_and_line(tmp_path):
    out = tmp_path / "t"
    tune(1, out_dir=str(out), n_scenarios=1)
    journal = out / JOURNAL
    lines = journal.read_bytes().split(b"\n")
    lines.insert(1, b"not a journal entry")
    journal.write_bytes(b"\n".join(lines))
    before = journal.read_bytes()
    result = _cli("--trials", "1", "--scenarios", "1", "--out", str(out))
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert f"the journal {journal} has an unreadable line 2" in result.stderr
    assert journal.read_bytes() == before


def test_a_failed_write_is_cut_back_off_the_journal(tmp_path, monkeypatch):
    """A fault-injecting disk: fsync fails after the bytes went in (ENOSPC); the journal is cut
    back to its whole entries and the error names the file."""
    out = tmp_path / "t"
    tune(2, out_dir=str(out), n_scenarios=1)
    journal = out / JOURNAL
    whole = journal.read_bytes()
    storage = local_storage(str(out))
    study = optuna.load_study(study_name=DEFAULT_STUDY, storage=storage)

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(tune_storage.os, "fsync", full)
    with pytest.raises(ValueError, match=f"cannot write to the journal {journal}"):
        study.set_user_attr("x", "y" * 1000)
    monkeypatch.undo()
    assert journal.read_bytes() == whole
    assert len(_complete(_study(out))) == 2


def test_a_real_full_disk_leaves_a_whole_journal(tmp_path):
    """A 256 KiB tmpfs (skipped where mounting is not allowed) filled to within a few pages:
    the worker stops with a message naming the journal, the journal stays whole, and once
    space is freed the next worker continues with every completed trial."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here (needs root with CAP_SYS_ADMIN)")
    try:
        out = mnt / "t"
        first = _cli("--trials", "2", "--scenarios", "1", "--out", str(out))
        assert first.returncode == 0, first.stderr[-2000:]
        filler = mnt / "filler"
        with open(filler, "wb", buffering=0) as fh:  # fill the disk, then give back a little: the next trials run out
            try:
                while True:
                    fh.write(b"\0" * 4096)
            except OSError:
                pass
        os.truncate(filler, max(0, os.path.getsize(filler) - 3 * 4096))
        full = _cli("--trials", "200", "--scenarios", "1", "--out", str(out))
        assert full.returncode == 2, full.stderr[-2000:]
        assert "Traceback" not in full.stderr and str(out) in full.stderr
        assert all(json.loads(line) for line in (out / JOURNAL).read_bytes().split(b"\n")[:-1])
        assert (out / JOURNAL).read_bytes().endswith(b"\n")
        done = _complete(_study(out))
        assert len(done) >= 2
        os.remove(filler)
        after = _cli("--trials", "1", "--scenarios", "1", "--out", str(out))
        assert after.returncode == 0, after.stderr[-2000:]
        assert set(done) < set(_complete(_study(out)))
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


# --- passwords --------------------------------------------------------------------------

def test_redact_hides_only_the_password():
    assert redact("postgresql://user:secret@127.0.0.1:1/db") == "postgresql://user:***@127.0.0.1:1/db"
    assert redact("postgresql+psycopg://u:p%40ss:w@h/db?x=1") == "postgresql+psycopg://u:***@h/db?x=1"
    assert redact("postgresql://user@host/db") == "postgresql://user@host/db"
    assert redact("sqlite:///tune.db") == "sqlite:///tune.db"
    assert scrub("failed for p@ss:w and p%40ss:w", "postgresql://u:p%40ss:w@h/db") == "failed for *** and ***"
    assert redact("postgresql://u:p@ss/wd@h:5432/db") == "postgresql://u:***@h:5432/db"  # unencoded @ and /
    assert redact("postgresql://u@h/db?sslmode=require&password=hunter2") == \
        "postgresql://u@h/db?sslmode=require&password=***"
    assert url_password("postgresql://u@h/db?password=hunter2") == "hunter2"
    assert url_password("postgresql://u:@h/db") is None and url_password(None) is None


@pytest.mark.parametrize("trials, url, shown", [  # nothing listens on port 1
    ("1", "postgresql://user:secret@127.0.0.1:1/db", "postgresql://user:***@127.0.0.1:1/db"),
    ("0", "postgresql://user:secret@127.0.0.1:1/db", "postgresql://user:***@127.0.0.1:1/db"),
    ("1", "postgresql://user@127.0.0.1:1/db?password=secret", "postgresql://user@127.0.0.1:1/db?password=***"),
])
def test_a_storage_password_is_never_printed_or_written(tmp_path, trials, url, shown):
    out = tmp_path / "t"
    result = _cli("--storage", url, "--trials", trials, "--scenarios", "1", "--out", str(out))
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "secret" not in result.stdout + result.stderr
    assert shown in result.stderr
    assert not out.exists()


# --- dead workers -----------------------------------------------------------------------

def _running_of(out, pid):
    try:
        study = _study(out)
    except Exception:  # not created yet
        return []
    return [t for t in study.get_trials(states=(optuna.trial.TrialState.RUNNING,))
            if t.user_attrs.get("worker", {}).get("pid") == pid]


def test_a_sigkilled_workers_trial_is_failed_by_the_next_worker(tmp_path):
    out = tmp_path / "t"
    worker = _start("--trials", "500", "--scenarios", "1", "--out", str(out))
    killed = None
    deadline = time.monotonic() + 300
    while killed is None and time.monotonic() < deadline:
        time.sleep(0.3)
        os.kill(worker.pid, signal.SIGSTOP)  # frozen while we look: the trial seen RUNNING is the one killed
        running = _running_of(out, worker.pid)
        if running:
            killed = running[0].number
            os.kill(worker.pid, signal.SIGKILL)
        else:
            os.kill(worker.pid, signal.SIGCONT)
    worker.communicate(timeout=60)
    assert killed is not None, "the worker never showed a running trial"
    assert [t.number for t in _running_of(out, worker.pid)] == [killed]  # Optuna alone keeps it RUNNING

    lock = out / (JOURNAL + ".lock")
    if lock.is_symlink():  # killed while holding the journal's lock: Optuna waits out its 30 s grace
        os.remove(lock)
    nxt = _cli("--trials", "1", "--scenarios", "1", "--out", str(out))
    assert nxt.returncode == 0, nxt.stderr[-2000:]
    assert f"trial {killed} of study" in nxt.stderr and f"pid {worker.pid}" in nxt.stderr
    study = _study(out)
    assert study.trials[killed].state == optuna.trial.TrialState.FAIL
    assert not study.get_trials(states=(optuna.trial.TrialState.RUNNING,))
    paper = [t for t in study.trials if t.state == COMPLETE and all(t.params[g] == 0.0 for g in GAINS)]
    assert len(paper) == 1  # the paper's gains run once even if their trial was the one killed


def test_worker_gone_knows_the_living_the_dead_and_other_hosts():
    me = tune_storage.worker_identity()
    assert not worker_gone(me)
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    assert worker_gone({**me, "pid": dead.pid, "start": None})
    zombie = subprocess.Popen([sys.executable, "-c", "pass"])
    time.sleep(1.0)  # exited, not reaped
    assert worker_gone({**me, "pid": zombie.pid, "start": None})
    zombie.wait()
    assert not worker_gone({**me, "host": me["host"] + "-elsewhere", "pid": dead.pid})
    assert not worker_gone({**me, "boot_id": "another-boot", "pid": dead.pid})
    assert not worker_gone({**me, "pid_ns": "pid:[1]", "pid": dead.pid})  # another container's
    assert not worker_gone(None) and not worker_gone({"host": me["host"]})
    parent = os.getppid()
    assert worker_gone({**me, "pid": parent, "start": -1})  # a live pid started at another time: reused
