"""Output folders that never overwrite or half-write a user's files: refused when they stand
(unless replacing is asked for), checked before any work, and written whole."""
import contextlib
import os
import shutil
import tempfile
from typing import Callable, Dict, Iterator


def check_out_dir(out: str, force: bool, option: str = "--out") -> str:
    """The output folder as an absolute path, refused if it stands (a file always; a folder
    unless ``force``) or if its parent folder does not exist."""
    if not isinstance(out, str) or not out:
        raise ValueError(f"{option} {out!r} must name a folder")
    out = os.path.abspath(out)
    if os.path.isfile(out):
        raise ValueError(f"{option} {out} is a file; name a new folder")
    if os.path.exists(out) and not force:
        raise ValueError(f"{option} {out} already exists; choose a new folder or pass --force to replace it")
    parent = os.path.dirname(out)
    if not os.path.isdir(parent):
        raise ValueError(f"{option} {out}: its parent folder {parent} does not exist")
    return out


@contextlib.contextmanager
def whole_folder(out: str) -> Iterator[str]:
    """A temporary folder beside ``out`` to write into; on success it becomes ``out`` (an old
    ``out`` is replaced only once the new one is complete), on failure it is removed."""
    parent = os.path.dirname(os.path.abspath(out))
    tmp = tempfile.mkdtemp(prefix=os.path.basename(out) + ".partial-", dir=parent)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)  # mkdtemp's folder is private; the result is an ordinary folder
    try:
        yield tmp
        if os.path.exists(out):
            old = tempfile.mkdtemp(prefix=os.path.basename(out) + ".old-", dir=parent)
            os.rename(out, os.path.join(old, "previous"))
            os.rename(tmp, out)
            shutil.rmtree(old)
        else:
            os.rename(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def write_whole(out: str, files: Dict[str, Callable[[str], None]]) -> None:
    """Write each named file by its writer (given the file's path) into ``out``, whole."""
    with whole_folder(out) as tmp:
        for name, writer in files.items():
            writer(os.path.join(tmp, name))


def write_file_whole(path: str, text: str) -> None:
    """Write one text file whole: into a temporary beside it (named by this process, so workers
    sharing a folder never write the same one), then renamed over ``path``."""
    tmp = f"{path}.{os.getpid()}.part"
    try:
        with open(tmp, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
