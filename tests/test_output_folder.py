"""The output-folder contract (contour_gym.output_folder) and the commands that follow it: every
refusal before the disk is touched, --force only over a folder contour-gym wrote, one writer at a
time, a full disk or a read-only folder a message with nothing half-written, and whole folders
under random kills (a property checked against the commands' own complete outputs)."""
import hashlib
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from contour_gym.cli import main
from contour_gym.output_folder import (MARKER, check_out_dir, claimed_out_dir, marker_of, write_marker,
                                       write_whole)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _circle_log(path, radius=10.0, wobble=0.002, n=400):
    """A recorded trajectory (time s, x mm, y mm) near a circle of the given radius."""
    t = np.linspace(0.0, 2.0, n)
    phase = np.pi * t
    r = radius + wobble * np.sin(7 * phase)
    np.savetxt(path, np.column_stack([t, r * np.cos(phase), r * np.sin(phase)]), delimiter=",",
               header="time,x,y", comments="")
    return str(path)


# ------------------------------------------------------------------ refusals before any write
def test_every_refusal_names_the_folder_and_touches_nothing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "a_file").write_text("mine")
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text("{}")
    cases = [
        (str(tmp_path / "a_file"), False, (), "is a file"),
        (".", True, (), "is the current folder or holds it"),
        (str(tmp_path.parent), True, (), "is the current folder or holds it"),
        (str(run), True, (str(run),), "is the input"),
        (str(tmp_path / "x"), False, (str(tmp_path / "x" / "log.csv"),), "holds the input"),
        (str(run), False, (), "already exists"),
        (str(run), True, (), "not written by contour-gym"),
        (str(tmp_path / "no" / "out"), False, (), "parent folder"),
        (str(tmp_path / ("n" * 250)), False, (), "characters"),
        ("", False, (), "must name a folder"),
    ]
    before = sorted(os.listdir(tmp_path))
    for out, force, inputs, says in cases:
        with pytest.raises(ValueError, match=says) as exc:
            check_out_dir(out, force, inputs=inputs)
        assert "--out" in str(exc.value)
    assert sorted(os.listdir(tmp_path)) == before and (run / "config.json").read_text() == "{}"


def test_missing_parents_are_made_only_when_asked_and_only_after_the_checks(tmp_path):
    out = tmp_path / "runs" / "deep" / "first"
    with pytest.raises(ValueError, match="parent folder"):
        check_out_dir(str(out), False)
    assert check_out_dir(str(out), False, make_parents=True) == str(out) and not (tmp_path / "runs").exists()
    (tmp_path / "a_file").write_text("mine")
    with pytest.raises(ValueError, match="is a file"):
        check_out_dir(str(tmp_path / "a_file" / "x" / "y"), False, make_parents=True)
    with claimed_out_dir(str(out), False, "train", make_parents=True):
        assert (tmp_path / "runs" / "deep").is_dir() and not out.exists()


def test_force_takes_an_empty_folder_but_not_a_users_files(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ValueError, match="already exists"):
        check_out_dir(str(empty), False)
    assert check_out_dir(str(empty), True) == str(empty)
    (empty / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="not written by contour-gym"):
        check_out_dir(str(empty), True)


def test_force_replaces_only_a_marked_folder_and_whole(tmp_path):
    out = tmp_path / "result"
    write_whole(str(out), {"a.txt": lambda p: open(p, "w").write("one")}, command="test")
    assert marker_of(str(out))["command"] == "test"
    assert check_out_dir(str(out), True) == str(out)
    write_whole(str(out), {"b.txt": lambda p: open(p, "w").write("two")}, command="test")
    assert sorted(os.listdir(out)) == [MARKER, "b.txt"] and sorted(os.listdir(tmp_path)) == ["result"]


def test_score_into_the_current_folder_with_force_deletes_nothing(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    log = _circle_log(tmp_path / "log.csv")
    assert main(["score", log, "--contour", "circle", "--radius", "10", "--out", ".", "--force"]) == 2
    assert "current folder" in capsys.readouterr().err and os.listdir(tmp_path) == ["log.csv"]
    # nor into a folder holding the log
    assert main(["score", log, "--contour", "circle", "--radius", "10", "--out", str(tmp_path.parent),
                 "--force"]) == 2
    assert os.path.isfile(log)


def test_evaluate_into_the_agent_folder_it_reads_is_refused(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    write_marker(str(run), "train")
    assert main(["evaluate", "--policy", f"agent:{run}", "--out", str(run), "--force", "--no-plots",
                 "--no-progress"]) == 2
    assert "is the input" in capsys.readouterr().err and os.listdir(run) == [MARKER]


def test_reproduce_refuses_a_standing_folder_before_running_anything(tmp_path, capsys):
    out = tmp_path / "repro"
    out.mkdir()
    (out / "fig11.png").write_text("old")
    started = time.perf_counter()
    assert main(["reproduce", "--quick", "--out", str(out), "--no-progress"]) == 2
    assert "already exists" in capsys.readouterr().err and time.perf_counter() - started < 5.0
    assert os.listdir(out) == ["fig11.png"]


# ------------------------------------------------------------------ one writer at a time
HOLD = r"""
import sys, time
from contour_gym.output_folder import claimed_out_dir
with claimed_out_dir(sys.argv[1], False, "evaluate"):
    print("holding", flush=True)
    time.sleep(30)
"""


def test_a_second_writer_is_refused_naming_the_first(tmp_path, capsys):
    out = tmp_path / "eval"
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "holding"
        assert main(["evaluate", "--policy", "reference", "--suite", "toolpath", "--seeds", "1", "--no-plots",
                     "--no-progress", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert "is being written by evaluate" in err and f"process {holder.pid}" in err
    finally:
        holder.kill()
        holder.wait()
    # a killed holder's lock goes with its process: the next writer gets the folder
    with claimed_out_dir(str(out), False, "evaluate"):
        pass


# ------------------------------------------------------------------ disks that fail
def _mount_tmpfs(path, options):
    os.makedirs(path, exist_ok=True)
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)], capture_output=True)
    if done.returncode != 0:
        if os.environ.get("CI"):
            pytest.fail(f"CI must be able to mount a tmpfs (as root): {done.stderr.decode()}")
        pytest.skip("mounting a tmpfs needs root")


@pytest.fixture
def small_disk(tmp_path):
    path = tmp_path / "small"
    _mount_tmpfs(path, "size=48k")
    yield path
    subprocess.run(["umount", "-l", str(path)])


@pytest.fixture
def read_only_disk(tmp_path):
    path = tmp_path / "ro"
    _mount_tmpfs(path, "ro,size=64k")
    yield path
    subprocess.run(["umount", "-l", str(path)])


def test_a_full_disk_is_a_message_and_leaves_nothing_half_written(small_disk, tmp_path, capsys):
    log = _circle_log(tmp_path / "log.csv")
    out = small_disk / "score"
    assert main(["score", log, "--contour", "circle", "--radius", "10", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("contour-gym score: No space left on device: ") and str(small_disk) in err
    assert os.listdir(small_disk) == []  # no partial folder, no lock file


def test_a_read_only_folder_is_refused_before_the_work(read_only_disk, tmp_path, capsys):
    log = _circle_log(tmp_path / "log.csv")
    assert main(["score", log, "--contour", "circle", "--radius", "10", "--out", str(read_only_disk / "s")]) == 2
    assert "cannot be written" in capsys.readouterr().err


def test_an_unreadable_input_is_a_message_naming_it(capsys):
    unreadable = "/proc/self/mem"  # a regular file whose read fails with EIO, for root too
    assert main(["score", unreadable, "--contour", "circle", "--radius", "10"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("contour-gym score: ") and unreadable in err and "Traceback" not in err


# ------------------------------------------------------------------ whole under random kills
def _content(folder):
    """The folder's files (marker aside) as name -> sha256, or None where it does not stand."""
    if not os.path.isdir(folder):
        return None
    out = {}
    for name in sorted(os.listdir(folder)):
        if name != MARKER:
            out[name] = hashlib.sha256(open(os.path.join(folder, name), "rb").read()).hexdigest()
    assert MARKER in os.listdir(folder), f"{folder} stands without its marker: {sorted(os.listdir(folder))}"
    json.load(open(os.path.join(folder, MARKER)))
    return out


def _score_command(log, radius, out):
    return [sys.executable, "-m", "contour_gym", "score", log, "--contour", "circle", "--radius", str(radius),
            "--out", out, "--force"]


@pytest.mark.slow
def test_any_sequence_of_killed_commands_leaves_the_old_folder_or_the_new_one_whole(tmp_path):
    """Two different scorings (A, B) into one folder, each run killed at a random moment or
    left to finish: after every command the folder is absent (before the first success), or
    exactly one complete output, A's or B's, never a mixture, and no temporary folder stays."""
    logs = {"A": (_circle_log(tmp_path / "a.csv", 10.0, 0.002), 10.0),
            "B": (_circle_log(tmp_path / "b.csv", 12.0, 0.004), 12.0)}
    reference = {}
    for key, (log, radius) in logs.items():  # each command's complete output, run alone
        folder = str(tmp_path / f"ref_{key}")
        subprocess.run(_score_command(log, radius, folder), check=True, capture_output=True)
        reference[key] = _content(folder)
    assert reference["A"] != reference["B"]
    out = str(tmp_path / "shared" / "score")
    os.makedirs(os.path.dirname(out))
    rng = np.random.default_rng(20)
    seen = set()
    for _ in range(10):
        key = "AB"[int(rng.integers(2))]
        log, radius = logs[key]
        child = subprocess.Popen(_score_command(log, radius, out), stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL)
        killed = rng.random() < 0.7
        if killed:  # somewhere in its run (start-up, work or writing)
            time.sleep(float(rng.uniform(0.0, 3.0)))
            child.send_signal(signal.SIGKILL)
        finished = child.wait() == 0
        now = _content(out)
        assert now is None or now in (reference["A"], reference["B"]), now
        if finished:
            assert now == reference[key]
        seen.add(None if now is None else ("A" if now == reference["A"] else "B"))
        leftovers = sorted(n for n in os.listdir(os.path.dirname(out)) if n != "score")
        if finished:  # it cleared what killed writers left
            assert leftovers == [], leftovers
        else:  # a killed writer's lock file and temporary folder, hidden; the next writer clears them
            assert all(n == ".score.lock" or n.startswith(".score.partial-") for n in leftovers), leftovers
    assert seen - {None}, "no command ever finished: the kills were too early to test anything"
