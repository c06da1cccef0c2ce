"""Tuner workers sharing one Optuna study on a PostgreSQL server (issue 10).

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
    read = [json.load(open(tmp_path / f"r{k}" / "tuned_gains.json")) for k in range(WORKERS)]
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
