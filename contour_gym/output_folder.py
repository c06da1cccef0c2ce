"""Output folders that never lose a user's files: the one contract every command that writes a
folder follows (docs/architecture.md, "Output folders").

1. Everything is checked before the disk is touched (:func:`check_out_dir`): the folder is not a
   file, not the current folder or one holding it, not an input of the command nor a folder
   holding one; its parent exists and can be written; its name leaves room for the temporary
   sibling. A standing folder is refused unless ``force``, and ``force`` replaces only a folder
   this project wrote (it holds the marker file :data:`MARKER`, which names the command) or an
   empty one, never arbitrary user files.
2. While a command writes, it holds an exclusive lock (:func:`claimed_out_dir`): a second
   writer is refused at once, with a message naming the first (its command, process and host).
3. The folder is written into a temporary sibling and renamed into place (:func:`whole_folder`):
   after any interruption the folder is the old one or the new one, whole, never a mixture.
"""
import contextlib
import datetime
import errno
import hashlib
import json
import os
import shutil
import socket
import tempfile
from typing import Callable, Dict, Iterator, Optional, Sequence, Union

#: the file in every folder a contour-gym command wrote: JSON naming the command, the version and when
MARKER = ".contour-gym.json"
#: room the temporary sibling's name needs beyond the folder's own (".NAME.partial-XXXXXXXX")
_SIBLING_ROOM = 24


def _inside(path: str, folder: str) -> bool:
    """Whether ``path`` is ``folder`` or lies inside it (both real, absolute paths)."""
    return path == folder or path.startswith(folder.rstrip(os.sep) + os.sep)


def sha256_of(path: str) -> str:
    """The sha256 of a file's bytes, in hex (read in 1 MiB blocks)."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def marker_of(folder: str) -> Optional[Dict]:
    """The marker of a folder a contour-gym command wrote, or None (no marker, or not readable JSON)."""
    try:
        with open(os.path.join(folder, MARKER)) as fh:
            data = json.load(fh)
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and "command" in data else None


def check_out_dir(out: str, force: bool, option: str = "--out", inputs: Sequence[Optional[str]] = (),
                  make_parents: bool = False) -> str:
    """The output folder as an absolute path, after every check that can be made before writing
    (the module's rule 1); ``inputs`` are the files and folders the command reads (None entries
    are skipped); with ``make_parents`` a missing parent is fine where its nearest standing
    ancestor is a folder that can be written (claimed_out_dir makes it, as `mkdir -p`, once every
    check has passed). Raises ValueError naming the option, the folder and what to do."""
    if not isinstance(out, str) or not out or "\0" in out:
        raise ValueError(f"{option} {out!r} must name a folder")
    out = os.path.abspath(out)
    real = os.path.realpath(out)
    if os.path.isfile(out):
        raise ValueError(f"{option} {out} is a file; name a new folder")
    if _inside(os.path.realpath(os.getcwd()), real):
        raise ValueError(f"{option} {out} is the current folder or holds it; name a new folder beside it")
    for item in inputs:
        if not item or item == "-":
            continue
        source = os.path.realpath(item)
        if _inside(source, real):
            what = "is" if source == real else "holds"
            raise ValueError(f"{option} {out} {what} the input {item}; name a new folder for the output")
    if os.path.exists(out):
        if not force:
            raise ValueError(f"{option} {out} already exists; choose a new folder or pass --force to replace it")
        empty = os.path.isdir(out) and not os.listdir(out)  # holds nothing to lose
        if not empty and (not os.path.isdir(out) or marker_of(out) is None):
            raise ValueError(f"{option} {out} was not written by contour-gym (it has no {MARKER}), so --force "
                             "does not replace it; remove it yourself or choose a new folder")
    parent = os.path.dirname(out)
    if not os.path.isdir(parent) and make_parents:
        while not os.path.exists(parent):  # the nearest standing ancestor is the one to write in
            parent = os.path.dirname(parent)
        if not os.path.isdir(parent):
            raise ValueError(f"{option} {out}: {parent} is a file, so no folder can be made under it")
    if not os.path.isdir(parent):
        raise ValueError(f"{option} {out}: its parent folder {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ValueError(f"{option} {out}: its parent folder {parent} cannot be written")
    try:
        name_max = os.pathconf(parent, "PC_NAME_MAX")
    except (OSError, ValueError):
        name_max = 255
    if len(os.fsencode(os.path.basename(out))) + _SIBLING_ROOM > name_max:
        raise ValueError(f"{option} {out}: the folder's name is {len(os.path.basename(out))} characters; at most "
                         f"{name_max - _SIBLING_ROOM} leave room for the temporary folder beside it")
    return out


def _lock_path(out: str) -> str:
    return os.path.join(os.path.dirname(out), f".{os.path.basename(out)}.lock")


def _holder(path: str) -> str:
    try:
        with open(path) as fh:
            who = json.load(fh)
        return f"{who.get('command', '?')} (process {who.get('pid', '?')} on {who.get('host', '?')})"
    except (OSError, ValueError):
        return "another process"


@contextlib.contextmanager
def out_dir_lock(out: str, command: str, option: str = "--out") -> Iterator[None]:
    """Hold an exclusive lock on ``out`` (a lock file beside it, removed afterwards); a second
    writer is refused at once with a ValueError naming the holder."""
    import fcntl

    path = _lock_path(out)
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise ValueError(f"{option} {out} is being written by {_holder(path)}; wait for it to finish "
                                 "or choose another folder") from None
            raise
        try:  # the file may have been removed by the holder that released it: lock the one on disk
            if os.stat(path).st_ino == os.fstat(fd).st_ino:
                break
        except FileNotFoundError:
            pass
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, json.dumps({"command": command, "pid": os.getpid(), "host": socket.gethostname()}).encode())
        yield
    finally:
        with contextlib.suppress(OSError):
            os.remove(path)
        os.close(fd)


@contextlib.contextmanager
def claimed_out_dir(out: str, force: bool, command: str, option: str = "--out",
                    inputs: Sequence[Optional[str]] = (), make_parents: bool = False) -> Iterator[str]:
    """Check ``out`` (:func:`check_out_dir`), then hold its lock while the body works and writes;
    the checks run again under the lock, as another writer may have finished in between. With
    ``make_parents`` its missing parent folders are made once the first checks pass."""
    check_out_dir(out, force, option, inputs, make_parents)
    path = os.path.abspath(out)
    if make_parents:
        os.makedirs(os.path.dirname(path), exist_ok=True)
    with out_dir_lock(path, command, option):
        path = check_out_dir(out, force, option, inputs)
        _remove_stale_siblings(path)
        yield path


def _remove_stale_siblings(out: str) -> None:
    """The temporary siblings a killed writer left (under the lock no writer is alive to own them)."""
    parent, name = os.path.split(out)
    for entry in os.listdir(parent):
        if entry.startswith((f".{name}.partial-", f".{name}.old-")):
            shutil.rmtree(os.path.join(parent, entry), ignore_errors=True)


def write_marker(folder: str, command: str) -> None:
    """The marker file that says a contour-gym command wrote ``folder``."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        release = version("contour-gym")
    except PackageNotFoundError:  # a checkout run without an install
        release = None
    stamp = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    with open(os.path.join(folder, MARKER), "w") as fh:
        json.dump({"command": command, "version": release, "written_utc": stamp}, fh)


def _exchange(a: str, b: str) -> bool:
    """Swap two paths in one atomic step (Linux renameat2 RENAME_EXCHANGE); False where the
    system cannot, and the caller falls back to two renames."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    done = renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0
    return done


@contextlib.contextmanager
def whole_folder(out: str, command: str = "contour-gym") -> Iterator[str]:
    """A temporary folder beside ``out`` to write into; on success it gets the marker and
    becomes ``out`` (an old ``out`` is replaced only once the new one is complete), on failure
    it is removed."""
    parent = os.path.dirname(os.path.abspath(out))
    tmp = tempfile.mkdtemp(prefix=f".{os.path.basename(out)}.partial-", dir=parent)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)  # mkdtemp's folder is private; the result is an ordinary folder
    try:
        yield tmp
        write_marker(tmp, command)
        if os.path.exists(out):
            if _exchange(tmp, out):  # one atomic step: the old folder now stands at tmp
                shutil.rmtree(tmp, ignore_errors=True)
            else:
                old = tempfile.mkdtemp(prefix=f".{os.path.basename(out)}.old-", dir=parent)
                os.rename(out, os.path.join(old, "previous"))
                os.rename(tmp, out)
                shutil.rmtree(old)
        else:
            os.rename(tmp, out)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        if exc.filename is None:  # a write that failed at a flush or close names no file: name the folder
            raise OSError(exc.errno, exc.strerror, out) from exc
        raise
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def write_whole(out: str, files: Dict[str, Callable[[str], None]], command: str = "contour-gym") -> None:
    """Write each named file by its writer (given the file's path) into ``out``, whole."""
    with whole_folder(out, command) as tmp:
        for name, writer in files.items():
            writer(os.path.join(tmp, name))


def replace_file_whole(path: str, write: Callable[[str], None]) -> None:
    """Write one file whole: ``write`` fills a temporary beside it (named by this process, so
    workers sharing a folder never write the same one; it keeps the extension, which some
    writers add when it is missing), which is flushed to disk and renamed over ``path``, so an
    interruption leaves the old file or the new one."""
    stem, ext = os.path.splitext(path)
    tmp = f"{stem}.{os.getpid()}.part{ext}"
    try:
        write(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def _write_to(data: Union[str, bytes]) -> Callable[[str], None]:
    def write(tmp: str) -> None:
        with open(tmp, "wb" if isinstance(data, bytes) else "w") as fh:
            fh.write(data)
    return write


def write_file_whole(path: str, data: Union[str, bytes]) -> None:
    """Write one text (or bytes) file whole (:func:`replace_file_whole`)."""
    replace_file_whole(path, _write_to(data))
