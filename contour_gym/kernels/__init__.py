"""The jitted kernels: geometry, plant, estimators, controllers and the closed loop.

numba's on-disk cache (cache=True) keys a function on its own file only, so an edit
to, say, estimators.py would leave loop.py's cached machine code stale, and an edit to
geometry.py the cached distance search of contours/distance.py. On import we hash every
kernel source and drop the package's cache files (kernels and contours) when it changed.
"""
import hashlib
import os
import sys
from pathlib import Path


def _cache_dirs():
    """Where numba caches the jitted code of kernels/ and contours/: each one's __pycache__,
    or with NUMBA_CACHE_DIR, its "<dirname>_<sha1 of the dir's path>" folder there (numba's
    user-provided cache locator)."""
    here = Path(__file__).parent
    dirs = (here, here.parent / "contours")
    root = os.environ.get("NUMBA_CACHE_DIR")
    if root:
        return [Path(root) / f"{d.name}_{hashlib.sha1(os.path.abspath(str(d)).encode()).hexdigest()}" for d in dirs]
    return [d / "__pycache__" for d in dirs]


def _drop_stale_numba_cache() -> None:
    here = Path(__file__).parent
    digest = hashlib.sha256()
    for src in sorted(here.glob("*.py")):
        digest.update(src.name.encode())
        digest.update(src.read_bytes())
    stamp = here / "__pycache__" / "kernel_sources.sha256"
    try:
        if stamp.exists() and stamp.read_text() == digest.hexdigest():
            return
        stale = [f for d in _cache_dirs() for f in d.glob("*.nb[ic]")]
        for f in stale:
            f.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest.hexdigest())
    except OSError:
        pass  # a read-only install: the cache, if any, was built from these very sources


def _announce_compiling() -> None:
    """Say once, on stderr, when the closed loop has no compiled code cached: the first call
    then compiles it, which takes seconds, and silence would look like a hang."""
    if not any(_cache_dirs()[0].glob("loop.*.nbi")):
        print("contour-gym: compiling the jitted kernels on first use (once per install and after an upgrade; "
              "about 10-20 s)", file=sys.stderr, flush=True)


_drop_stale_numba_cache()
_announce_compiling()
