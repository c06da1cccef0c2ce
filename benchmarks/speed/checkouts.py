"""Other revisions of this repository checked out beside it (temporary git worktrees), for the
scripts that time two checkouts interleaved in one run."""
import contextlib
import os
import subprocess
import tempfile
from typing import Dict, Iterator, Optional

#: the checkout this script lies in
HERE = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@contextlib.contextmanager
def checkouts(revisions: Dict[str, Optional[str]]) -> Iterator[Dict[str, str]]:
    """name -> the root of that revision's temporary worktree (None: this checkout as it is),
    removed afterwards."""
    with tempfile.TemporaryDirectory() as tmp:
        roots, made = {}, []
        try:
            for name, rev in revisions.items():
                if rev is None:
                    roots[name] = HERE
                    continue
                root = os.path.join(tmp, name)
                subprocess.run(["git", "-C", HERE, "worktree", "add", "--detach", root, rev], check=True,
                               capture_output=True)
                made.append(root)
                roots[name] = root
            yield roots
        finally:
            for root in made:
                subprocess.run(["git", "-C", HERE, "worktree", "remove", "--force", root], check=True)
