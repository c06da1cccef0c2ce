"""The jitted kernels: geometry, plant, estimators, controllers and the closed loop.

numba's on-disk cache (cache=True) keys a function on its own file only, so an edit
to, say, estimators.py would leave loop.py's cached machine code stale, and an edit to
geometry.py the cached distance search of contours/distance.py. On import we hash every
kernel source and drop the package's cache files (kernels and contours) when it changed.
"""
import hashlib
import os
from pathlib import Path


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
        stale = [f for d in (here, here.parent / "contours") for f in (d / "__pycache__").glob("*.nb[ic]")]
        if os.environ.get("NUMBA_CACHE_DIR"):
            stale += [f for f in Path(os.environ["NUMBA_CACHE_DIR"]).rglob("*.nb[ic]") if "contour_gym" in str(f)]
        for f in stale:
            f.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest.hexdigest())
    except OSError:
        pass  # a read-only install: the cache, if any, was built from these very sources


_drop_stale_numba_cache()
