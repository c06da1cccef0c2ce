"""What a wheel carries: every data file the package reads is in pyproject's package-data."""
import fnmatch
import os
import subprocess
import tomllib

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")


def test_every_tracked_data_file_of_a_package_matches_its_package_data_globs():
    with open(os.path.join(ROOT, "pyproject.toml"), "rb") as fh:
        globs = tomllib.load(fh)["tool"]["setuptools"]["package-data"]
    tracked = subprocess.run(["git", "ls-files", *globs], cwd=ROOT, capture_output=True, text=True,
                             check=True).stdout.split()
    assert tracked, "git ls-files found no package files"
    missing = []
    for path in tracked:
        package, _, inner = path.partition("/")
        if path.endswith(".py") or package not in globs:
            continue
        # setuptools' package-data globs: a * stays within one folder
        if not any(fnmatch.fnmatch(inner, g) and inner.count("/") == g.count("/") for g in globs[package]):
            missing.append(path)
    assert not missing, f"files a wheel would leave out (add them to package-data): {missing}"
