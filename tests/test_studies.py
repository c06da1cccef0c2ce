"""benchmarks/studies: every study writes its own results folder (--out, --force) and imports
nothing private and no sys.path edit; benchmarks/speed and benchmarks/calibration edit no sys.path."""
import ast
import glob
import importlib.util
import os

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STUDIES = sorted(glob.glob(os.path.join(ROOT, "benchmarks", "studies", "*.py")))
SCRIPTS = STUDIES + sorted(glob.glob(os.path.join(ROOT, "benchmarks", "speed", "*.py"))) + \
    sorted(glob.glob(os.path.join(ROOT, "benchmarks", "calibration", "*.py")))


def _load(path):
    spec = importlib.util.spec_from_file_location(os.path.basename(path)[:-3], path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("path", SCRIPTS, ids=os.path.basename)
def test_no_sys_path_edit_and_no_private_import(path):
    tree = ast.parse(open(path).read())
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr == "path" and getattr(node.value, "id", None) == "sys":
            raise AssertionError(f"{path} touches sys.path (line {node.lineno})")
        if isinstance(node, ast.ImportFrom):
            private = [a.name for a in node.names if a.name.startswith("_")]
            assert not private, f"{path} imports the private {private} from {node.module}"


@pytest.mark.parametrize("path", [p for p in STUDIES if not p.endswith("paper_suite_regression.py")],
                         ids=os.path.basename)
def test_every_study_takes_an_out_folder_and_force(path, capsys):
    with pytest.raises(SystemExit) as exc:
        _load(path).main(["--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert "--out" in text and "--force" in text


def test_paper_suite_regression_snapshot_takes_an_out_folder(capsys):
    module = _load(os.path.join(ROOT, "benchmarks", "studies", "paper_suite_regression.py"))
    with pytest.raises(SystemExit):
        module.main(["snapshot", "--help"])
    assert "--out" in capsys.readouterr().out


def test_cee_reading_study_chooses_beta_by_its_written_rule():
    """benchmarks/studies/cee_reading.py: of the betas passing Fig. 11's shape and Fig. 12 within x10,
    the one whose factors are nearest the paper's; none passing, none chosen; the grid is checked."""
    study = _load(os.path.join(ROOT, "benchmarks", "studies", "cee_reading.py"))

    def row(beta, shape, within, dist):
        return {"reading": {"step_fraction": beta}, "fig11_shape": {"holds": shape},
                "fig12_verdict": {"holds": within, "log10_distance": dist}}

    rows = [row(0.3, True, False, 1.2), row(0.4, True, True, 0.6), row(0.45, True, True, 0.3),
            row(0.5, False, True, 0.1), row(0.55, True, True, 0.3)]
    assert study.choose(rows)["reading"]["step_fraction"] == 0.45  # 0.5 is nearer but fails Fig. 11; a tie keeps 0.45
    assert study.choose([row(0.3, True, False, 1.2), row(0.5, False, True, 0.1)]) is None
    assert study.parse_grid("0.1:0.3:0.1") == [0.1, 0.2, 0.3]
    with pytest.raises(ValueError, match=r"outside the allowed range \(0, 1\]"):
        study.parse_grid("0.5,1.5")
