"""baselines.study_record: a study's results folder, whole, with meta.json."""
import hashlib
import json
import os
import sys

import pytest

from contour_gym.output_folder import MARKER, write_marker

from baselines.study_record import StudyRecord, command_as_typed, git_state, package_versions, policy_files


def _sha(path):
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


def test_meta_json_holds_the_command_commit_versions_seeds_and_input_hashes(tmp_path, capsys):
    data = tmp_path / "input.json"
    data.write_text('{"x": 1}')
    out = tmp_path / "study"
    argv = ["--out", str(out), "--draws", "3"]
    record = StudyRecord(str(out), module="benchmarks.studies.some_study", argv=argv, seeds={"first_seed": 7},
                         inputs=[str(data)])
    record.print("line one", 2)
    record.print("line two")
    record.add_json("figures.json", {"a": [1, 2]})
    assert not out.exists()  # nothing is written before write()
    assert record.write() == str(out)
    assert capsys.readouterr().out == "line one 2\nline two\n"
    assert sorted(os.listdir(out)) == [MARKER, "figures.json", "meta.json", "report.txt"]
    assert (out / "report.txt").read_text() == "line one 2\nline two\n"
    meta = json.loads((out / "meta.json").read_text())
    # called from Python (not the command line): the module's command with the argv it was given
    assert meta["command"] == f"python -m benchmarks.studies.some_study --out {out} --draws 3"
    assert meta["rebuild"] == meta["command"] + " --force"
    assert meta["argv"] == argv
    assert meta["seeds"] == {"first_seed": 7}
    assert meta["inputs"] == {str(data): _sha(data)}
    assert meta["outputs"] == {"figures.json": _sha(out / "figures.json"), "report.txt": _sha(out / "report.txt")}
    assert meta["git"] == git_state()
    versions = meta["versions"]
    assert {"python", "numpy", "numba", "gymnasium", "contour-gym"} <= set(versions)
    import numpy

    assert versions["numpy"] == numpy.__version__
    assert ("torch" in versions) == ("torch" in sys.modules)


def test_the_command_as_typed_is_the_interpreters_own_when_run_from_the_command_line(monkeypatch):
    monkeypatch.setattr(sys, "argv", ["/x/benchmarks/studies/s.py", "--out", "d"])
    monkeypatch.setattr(sys, "orig_argv", ["/usr/bin/python3.11", "-m", "benchmarks.studies.s", "--out", "d"])
    assert command_as_typed(["--out", "d"], "benchmarks.studies.s") == ["python", "-m", "benchmarks.studies.s",
                                                                        "--out", "d"]
    assert command_as_typed(["--out", "e"], "m") == ["python", "-m", "m", "--out", "e"]


def test_a_standing_folder_is_refused_unless_forced_and_then_replaced_whole(tmp_path):
    out = tmp_path / "study"
    out.mkdir()
    (out / "old.txt").write_text("old")
    with pytest.raises(ValueError, match="already exists"):
        StudyRecord(str(out), module="m", argv=[])
    assert (out / "old.txt").read_text() == "old"
    with pytest.raises(ValueError, match="parent folder"):
        StudyRecord(str(tmp_path / "no" / "study"), module="m", argv=[])
    with pytest.raises(ValueError, match="not written by contour-gym"):  # --force spares a user's folder
        StudyRecord(str(out), module="m", argv=[], force=True)
    assert (out / "old.txt").read_text() == "old"
    write_marker(str(out), "study m")  # as an earlier run of the study left it
    record = StudyRecord(str(out), module="m", argv=[], force=True)
    record.add_text("new.txt", "new")
    record.write()
    assert sorted(os.listdir(out)) == [MARKER, "meta.json", "new.txt"]
    assert sorted(os.listdir(tmp_path)) == ["study"]


def test_an_exception_while_writing_leaves_no_half_folder(tmp_path):
    out = tmp_path / "study"
    record = StudyRecord(str(out), module="m", argv=[])
    record.add_text("first.txt", "written")

    def fails(path):
        raise RuntimeError("the figure failed")

    record.add_file("second.png", fails)
    with pytest.raises(RuntimeError, match="the figure failed"):
        record.write()
    assert os.listdir(tmp_path) == []
    # and over a standing folder (forced), the old one is kept
    out.mkdir()
    (out / "old.txt").write_text("old")
    write_marker(str(out), "study m")
    record = StudyRecord(str(out), module="m", argv=[], force=True)
    record.add_file("second.png", fails)
    with pytest.raises(RuntimeError):
        record.write()
    assert sorted(os.listdir(tmp_path)) == ["study"] and sorted(os.listdir(out)) == [MARKER, "old.txt"]


def test_names_are_plain_and_given_once(tmp_path):
    record = StudyRecord(str(tmp_path / "s"), module="m", argv=[])
    record.add_text("a.txt", "")
    for bad in ("a.txt", "meta.json", "report.txt", "sub/b.txt"):
        with pytest.raises(ValueError):
            record.add_text(bad, "")


def test_policy_files_name_what_a_policy_reads(tmp_path):
    gains = tmp_path / "g.json"
    gains.write_text("{}")
    agent = tmp_path / "agent"
    agent.mkdir()
    for name in ("config.json", "best_model.zip"):
        (agent / name).write_text("")
    (agent / "eval").mkdir()
    assert policy_files("reference") == [] and policy_files("vg-ccc") == []
    assert policy_files(f"tuned:{gains}") == [str(gains)]
    assert policy_files(f"agent:{agent}") == [str(agent / "best_model.zip"), str(agent / "config.json")]
    with pytest.raises(ValueError, match="does not exist"):
        policy_files(f"agent:{tmp_path / 'none'}")
    assert all(os.path.isfile(p) for p in policy_files("tuned"))


def test_package_versions_name_python():
    assert package_versions()["python"] == ".".join(map(str, sys.version_info[:3]))
