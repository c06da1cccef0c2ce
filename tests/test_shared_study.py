"""Tuner workers sharing one Optuna study on a PostgreSQL server (issue 10); its objective
recorded, the storage password never shown (issue 21).

The server's URL comes from CONTOUR_GYM_TEST_POSTGRES (`.ci/run` starts a throwaway server
and sets it, with CONTOUR_GYM_REQUIRE_POSTGRES=1 so the test cannot silently skip there).
"""
import json
import os
import subprocess
import sys
import uuid

import pytest

GAINS = ("gamma", "a", "b", "kappa", "mu")
WORKERS = 3
TRIALS_EACH = 4


@pytest.fixture
def postgres_url():
    url = os.environ.get("CONTOUR_GYM_TEST_POSTGRES")
    if not url:
        if os.environ.get("CONTOUR_GYM_REQUIRE_POSTGRES") == "1":
            pytest.fail("CONTOUR_GYM_REQUIRE_POSTGRES=1 but CONTOUR_GYM_TEST_POSTGRES names no server")
        pytest.skip("no PostgreSQL server: set CONTOUR_GYM_TEST_POSTGRES=postgresql://user@host:port/db")
    return url


def _start(args):
    cmd = [sys.executable, "-m", "contour_gym", "tune-gains", "--scenarios", "1", "--no-progress", *args]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _finish(procs):
    outs = [p.communicate(timeout=600) for p in procs]
    assert [p.returncode for p in procs] == [0] * len(procs), [err[-2000:] for _, err in outs]


def test_three_workers_share_one_postgres_study(postgres_url, tmp_path):
    """Three workers started at once on a new study in a new database schema: none fails, no
    trial is lost (the count is the sum of the workers'), no two trials propose the same
    gains, the paper's gains run once, and the best trial read back by three more processes
    is the same for each and is the study's best."""
    import optuna

    study_name = f"shared-{uuid.uuid4().hex[:12]}"
    common = ["--storage", postgres_url, "--study", study_name]
    _finish([_start([*common, "--trials", str(TRIALS_EACH), "--out", str(tmp_path / f"w{k}")])
             for k in range(WORKERS)])

    study = optuna.load_study(study_name=study_name, storage=postgres_url)
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert len(done) == len(study.trials) == WORKERS * TRIALS_EACH
    params = [tuple(round(t.params[g], 12) for g in GAINS) for t in done]
    assert len(set(params)) == len(params)
    assert params.count((0.0,) * len(GAINS)) == 1

    _finish([_start([*common, "--trials", "0", "--out", str(tmp_path / f"r{k}")]) for k in range(WORKERS)])
    # one result file per study: tuned_gains_<study>.json for any but the default study name
    read = [json.load(open(tmp_path / f"r{k}" / f"tuned_gains_{study_name}.json")) for k in range(WORKERS)]
    assert all(r["trials"] == WORKERS * TRIALS_EACH for r in read)
    assert all(r["objective_cost_per_step"] == study.best_value for r in read)
    assert all(r["action"] == {g: study.best_params[g] for g in GAINS} for r in read)
    assert all(r["storage"] == postgres_url for r in read)


def test_reading_back_a_study_that_does_not_exist_is_a_clear_error(postgres_url, tmp_path):
    out = tmp_path / "r"
    proc = _start(["--storage", postgres_url, "--study", f"missing-{uuid.uuid4().hex[:8]}", "--trials", "0",
                   "--out", str(out)])
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 2 and "does not exist" in err and "Traceback" not in err
    assert not out.exists()


def _with_password(url, password):
    scheme, rest = url.split("://", 1)
    user, host = rest.split("@", 1) if "@" in rest else ("postgres", rest)
    if ":" in user:
        pytest.skip("CONTOUR_GYM_TEST_POSTGRES already carries a password")
    return f"{scheme}://{user}:{password}@{host}"


def test_a_password_in_the_storage_url_is_never_written_or_printed(postgres_url, tmp_path):
    """The throwaway server trusts every login, so a URL with a password connects: the study
    runs, and the password is in neither the output, the messages nor any file of --out."""
    url = _with_password(postgres_url, "s3cr3t-pw")
    study_name = f"pw-{uuid.uuid4().hex[:12]}"
    out = tmp_path / "w"
    proc = _start(["--storage", url, "--study", study_name, "--trials", "1", "--out", str(out)])
    stdout, stderr = proc.communicate(timeout=600)
    assert proc.returncode == 0, stderr[-2000:]
    assert "s3cr3t-pw" not in stdout + stderr
    saved = json.load(open(out / f"tuned_gains_{study_name}.json"))
    assert saved["storage"] == url.replace("s3cr3t-pw", "***")
    for path in out.rglob("*"):
        assert b"s3cr3t-pw" not in path.read_bytes(), path
    bad = _start(["--storage", url, "--study", study_name, "--trials", "1", "--plant", "ideal", "--out", str(out)])
    _, err = bad.communicate(timeout=600)  # a refusal's message names the storage without it too
    assert bad.returncode == 2 and "s3cr3t-pw" not in err and "another objective" in err


def test_two_workers_of_two_objectives_on_one_new_database_study_one_is_refused(postgres_url, tmp_path):
    study_name = f"mixed-{uuid.uuid4().hex[:12]}"
    procs = [_start(["--storage", postgres_url, "--study", study_name, "--trials", "2", "--scenarios", "1",
                     "--plant", plant, "--out", str(tmp_path / plant)]) for plant in ("bench", "lab")]
    outs = [p.communicate(timeout=600) for p in procs]
    assert sorted(p.returncode for p in procs) == [0, 2], [err[-1500:] for _, err in outs]
    refused = next(err for p, (_, err) in zip(procs, outs) if p.returncode == 2)
    assert 'plant = "' in refused and "in the study" in refused and "Traceback" not in refused
    import optuna

    study = optuna.load_study(study_name=study_name, storage=postgres_url)
    assert len(study.trials) == 2 and study.user_attrs["objective"]["scenarios"] == 1
