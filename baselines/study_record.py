"""A study's results folder, written by the study itself and whole, with a ``meta.json`` that
says how to rebuild it.

A study makes a :class:`StudyRecord` before its work (the folder is checked then: a standing
folder is refused unless ``force``, and the inputs are hashed as they are read), prints its
report through :meth:`StudyRecord.print` (to stdout as before, and kept for ``report.txt``),
adds its figures with :meth:`StudyRecord.add_json`, and calls :meth:`StudyRecord.write` at the
end. Nothing is written before that call, and the call writes into a temporary folder beside
the target that is renamed into place only once every file is in it
(:func:`contour_gym.output_folder.write_whole`): an exception leaves no half folder.

``meta.json`` holds the command as typed (``sys.orig_argv`` when the study runs from the
command line, so running that command from ``cwd`` rebuilds the folder; ``rebuild`` is the same
with ``--force``, which replaces the standing folder), the git commit of the code that ran and
whether its tracked files differed from that commit, the versions of python and the packages,
the seeds, and the sha256 of every input file.
"""
import argparse
import datetime
import importlib.metadata
import json
import os
import platform
import shlex
import subprocess
import sys
import time
from typing import Any, Callable, Dict, List, Optional, Sequence

from contour_gym.output_folder import check_out_dir, claimed_out_dir, sha256_of, write_whole

#: always recorded (distribution name -> import name)
CORE_PACKAGES = {"contour-gym": "contour_gym", "numpy": "numpy", "numba": "numba", "gymnasium": "gymnasium"}
#: recorded when the study imported them
OPTIONAL_PACKAGES = {"stable-baselines3": "stable_baselines3", "torch": "torch", "optuna": "optuna",
                     "rliable": "rliable", "matplotlib": "matplotlib", "scipy": "scipy"}

META_NAME = "meta.json"
REPORT_NAME = "report.txt"


def code_root() -> str:
    """The folder that holds the ``baselines`` package that runs (a checkout's root)."""
    return os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def git_state(root: Optional[str] = None) -> Dict[str, Any]:
    """``{"commit": sha or None, "dirty": bool or None}`` of the checkout at ``root``; dirty means a
    tracked file differs from the commit (untracked files, such as new results, do not count)."""
    root = root or code_root()
    try:
        commit = subprocess.run(["git", "-C", root, "rev-parse", "HEAD"], capture_output=True, text=True,
                                check=True).stdout.strip()
        status = subprocess.run(["git", "-C", root, "status", "--porcelain", "--untracked-files=no"],
                                capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return {"commit": None, "dirty": None}
    return {"commit": commit, "dirty": bool(status.strip())}


def package_versions() -> Dict[str, Optional[str]]:
    """python and the core packages always; the optional ones when they are imported."""
    out: Dict[str, Optional[str]] = {"python": platform.python_version()}
    for dist, module in {**CORE_PACKAGES, **OPTIONAL_PACKAGES}.items():
        if dist in CORE_PACKAGES or module in sys.modules:
            try:
                out[dist] = importlib.metadata.version(dist)
            except importlib.metadata.PackageNotFoundError:
                out[dist] = getattr(sys.modules.get(module), "__version__", None)
    return out


def command_as_typed(argv: Sequence[str], module: str) -> List[str]:
    """The command line that ran the study: ``sys.orig_argv`` when ``argv`` is what the command
    line gave (``sys.argv[1:]``), else (a call from Python, e.g. a test) ``python -m MODULE ARGV``."""
    argv = list(argv)
    if argv == sys.argv[1:] and getattr(sys, "orig_argv", None):
        typed = list(sys.orig_argv)
        if os.path.basename(typed[0]).startswith("python"):  # a shim (pyenv, a venv) resolves it to a path
            typed[0] = "python"
        return typed
    return ["python", "-m", module, *argv]


def policy_files(spec: str) -> List[str]:
    """The files a policy spec of ``baselines.policies.make_policy`` reads (the shipped ones as
    paths relative to the working folder when they lie under it): a tuned gains file, or every
    file at the top of an agent's folder. None for the paper's baselines."""
    from baselines.policies import SHIPPED_DIR

    if spec == "tuned" or spec.startswith("tuned:"):
        paths = [spec[len("tuned:"):] if spec.startswith("tuned:") else os.path.join(SHIPPED_DIR, "tuned_gains.json")]
    elif spec.startswith("family-tuned:"):
        from baselines.policies import family_tuned_path

        paths = [family_tuned_path(spec[len("family-tuned:"):])]
    elif spec == "pretrained" or spec.startswith(("agent:", "agent-pickle:", "frozen:")):
        folder = spec.split(":", 1)[1] if ":" in spec else os.path.join(SHIPPED_DIR, "agent")
        if not os.path.isdir(folder):
            raise ValueError(f"agent folder {folder!r} does not exist")
        paths = [os.path.join(folder, f) for f in sorted(os.listdir(folder)) if os.path.isfile(os.path.join(folder, f))]
    else:
        return []
    return [_relative(os.path.normpath(os.path.abspath(p)), os.getcwd()) for p in paths]


def _relative(path: str, start: str) -> str:
    rel = os.path.relpath(path, start)
    return path if rel.startswith("..") else rel


class StudyRecord:
    """The results folder of one study run (see the module's docstring).

    ``argv`` is the list the study's parser read (``None``: ``sys.argv[1:]``); ``module`` the
    study's module name, for the command when it was called from Python; ``seeds`` a dict of
    every seed the study used; ``inputs`` the files it reads (hashed now). Raises ValueError for
    a standing folder (unless ``force``) or a missing parent folder, before any work."""

    def __init__(self, out: str, *, module: str, argv: Optional[Sequence[str]] = None, force: bool = False,
                 seeds: Optional[Dict[str, Any]] = None, inputs: Sequence[str] = (), option: str = "--out"):
        self.out = check_out_dir(out, force, option, inputs)
        self.force, self.option, self.module = force, option, module
        self.argv = list(sys.argv[1:] if argv is None else argv)
        self.command = command_as_typed(self.argv, module)
        self.seeds = dict(seeds or {})
        self.inputs = {p: sha256_of(p) for p in inputs}
        self.started = time.time()
        self.lines: List[str] = []
        self.files: Dict[str, Callable[[str], None]] = {}

    def print(self, *args: Any, sep: str = " ") -> None:
        """Print a line of the report to stdout and keep it for report.txt."""
        text = sep.join(str(a) for a in args)
        print(text, flush=True)
        self.lines.append(text)

    def add_text(self, name: str, text: str) -> None:
        self._add(name, lambda path: _write_text(path, text))

    def add_json(self, name: str, obj: Any) -> None:
        self.add_text(name, json.dumps(obj, indent=1) + "\n")

    def add_file(self, name: str, writer: Callable[[str], None]) -> None:
        """A file written by ``writer(path)`` (e.g. a figure's savefig)."""
        self._add(name, writer)

    def _add(self, name: str, writer: Callable[[str], None]) -> None:
        if name in self.files or name in (META_NAME, REPORT_NAME) or os.path.basename(name) != name:
            raise ValueError(f"{name!r}: a file of the folder is named once, by a plain name other than "
                             f"{META_NAME} and {REPORT_NAME}")
        self.files[name] = writer

    def meta(self) -> Dict[str, Any]:
        """What meta.json holds (without the output hashes, added on writing)."""
        cwd = os.getcwd()
        root = code_root()
        rebuild = list(self.command)
        if "--force" not in rebuild:
            rebuild.append("--force")
        import contour_gym

        return {
            "command": shlex.join(self.command),
            "rebuild": shlex.join(rebuild),
            "cwd": _relative(cwd, root),
            "argv": self.argv,
            "git": git_state(root),
            "code": {"contour_gym": _relative(os.path.dirname(os.path.abspath(contour_gym.__file__)), cwd),
                     "baselines": _relative(os.path.join(root, "baselines"), cwd)},
            "python_executable": sys.executable,
            "versions": package_versions(),
            "seeds": self.seeds,
            "inputs": self.inputs,
            "environment": {k: os.environ[k] for k in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "PYTHONHASHSEED")
                            if k in os.environ},
            "started_utc": _utc(self.started),
            "finished_utc": _utc(time.time()),
            "wall_s": round(time.time() - self.started, 1),
        }

    def write(self) -> str:
        """Write report.txt (when anything was printed), the added files and meta.json, whole;
        returns the folder's path."""
        files = dict(self.files)
        if self.lines:
            report = "\n".join(self.lines) + "\n"
            files[REPORT_NAME] = lambda path: _write_text(path, report)
        meta = self.meta()
        hashes: Dict[str, str] = {}

        def write_meta(path: str) -> None:
            folder = os.path.dirname(path)
            for name in sorted(files):
                hashes[name] = sha256_of(os.path.join(folder, name))
            _write_text(path, json.dumps(dict(meta, outputs=hashes), indent=1) + "\n")

        # locked against a second writer, and checked again under the lock (one may have finished)
        with claimed_out_dir(self.out, self.force, f"study {self.module}", self.option, list(self.inputs)):
            write_whole(self.out, {**files, META_NAME: write_meta}, command=f"study {self.module}")
        return self.out


def _write_text(path: str, text: str) -> None:
    with open(path, "w") as fh:
        fh.write(text)


def _utc(t: float) -> str:
    return datetime.datetime.fromtimestamp(t, datetime.timezone.utc).isoformat(timespec="seconds")


def add_out_arguments(parser: argparse.ArgumentParser, default: Optional[str] = None) -> None:
    """The --out folder (required unless a default is given) and --force of a study."""
    parser.add_argument("--out", required=default is None, default=default,
                        help="the results folder to write (a new folder" +
                             (f"; default {default})" if default else ")"))
    parser.add_argument("--force", action="store_true", help="replace a standing --out folder that contour-gym wrote")


def add_draw_arguments(parser: argparse.ArgumentParser, first_seed: int) -> None:
    """--draws (how many fresh training draws, 96 by default) and --first-seed (their first seed)."""
    parser.add_argument("--draws", type=int, default=96, help="fresh training draws, in [2, 4096]")
    parser.add_argument("--first-seed", type=int, default=first_seed, help="the first draw's seed, in [0, 2**32]")


def check_draw_arguments(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Refuse --draws or --first-seed outside their ranges (parser.error names the option and value)."""
    if not 2 <= args.draws <= 4096:
        parser.error(f"--draws = {args.draws} must be in [2, 4096]")
    if not 0 <= args.first_seed <= 2 ** 32:
        parser.error(f"--first-seed = {args.first_seed} must be in [0, 2**32]")


def open_record(parser: argparse.ArgumentParser, args: argparse.Namespace, *, module: str,
                argv: Optional[Sequence[str]] = None, seeds: Optional[Dict[str, Any]] = None,
                inputs: Sequence[str] = ()) -> StudyRecord:
    """A StudyRecord for the parsed --out/--force, a refusal a parser error."""
    try:
        return StudyRecord(args.out, module=module, argv=argv, force=args.force, seeds=seeds, inputs=inputs)
    except (ValueError, OSError) as exc:
        parser.error(str(exc))
