"""The house's rules, read off the source tree itself (no import of the packages, so fast).

Truth: the files on disk. Three rules of issue 20:

1. Every public function and method (no leading underscore) of contour_gym/, agents/ and
   baselines/ has complete annotations: a return annotation and one on every parameter but
   the first (self / cls) of a method, *args and **kwargs included. Exempt: jitted numba
   kernels (a decorator whose name holds "jit", or numba's vectorize, guvectorize, cfunc,
   stencil), which take arrays and want no hints, and nested functions (defined inside
   another function). An AST scan; the offenders are named file:line:name.
2. contour_gym/ keeps at most 6 loose modules beside __init__.py, __main__.py and cli.py:
   everything else lives in a subpackage (kernels, contours, sim, viz, envs, paper, speed).
3. README.md is a short front page: at most 200 lines, its first ```python block opening
   by line 40.
"""

from __future__ import annotations

import ast
from pathlib import Path
from typing import Iterator, List, Tuple, Union

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("contour_gym", "agents", "baselines")
JIT_DECORATORS = ("vectorize", "guvectorize", "cfunc", "stencil")
MAX_LOOSE_MODULES = 6
ENTRY_MODULES = ("__init__.py", "__main__.py", "cli.py")
README_MAX_LINES = 200
README_FIRST_PYTHON_BY = 40

Function = Union[ast.FunctionDef, ast.AsyncFunctionDef]


def _decorator_name(node: ast.expr) -> str:
    if isinstance(node, ast.Call):
        node = node.func
    if isinstance(node, ast.Attribute):
        return node.attr
    if isinstance(node, ast.Name):
        return node.id
    return ""


def is_jitted(fn: Function) -> bool:
    names = [_decorator_name(d) for d in fn.decorator_list]
    return any("jit" in n.lower() or n in JIT_DECORATORS for n in names)


def unannotated(fn: Function, in_class: bool) -> List[str]:
    """The parameters (and "return") of ``fn`` that lack an annotation."""
    args = fn.args
    positional = args.posonlyargs + args.args
    is_static = any(_decorator_name(d) == "staticmethod" for d in fn.decorator_list)
    if in_class and not is_static and positional:
        positional = positional[1:]  # self, or cls of a classmethod
    params = positional + args.kwonlyargs
    missing = [p.arg for p in params if p.annotation is None]
    if args.vararg is not None and args.vararg.annotation is None:
        missing.append("*" + args.vararg.arg)
    if args.kwarg is not None and args.kwarg.annotation is None:
        missing.append("**" + args.kwarg.arg)
    if fn.returns is None:
        missing.append("return")
    return missing


def public_functions(body: List[ast.stmt], in_class: bool = False) -> Iterator[Tuple[Function, bool]]:
    """(function, is a method) of every public, non-jitted, non-nested def in ``body``: at module
    level (also inside if / try blocks there) and in classes, not inside another function."""
    for node in body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            if not node.name.startswith("_") and not is_jitted(node):
                yield node, in_class
            # a def inside a function is nested: not looked into
        elif isinstance(node, ast.ClassDef):
            yield from public_functions(node.body, True)
        else:
            for field in ("body", "orelse", "finalbody", "handlers"):
                block = getattr(node, field, None)
                if isinstance(block, list):
                    yield from public_functions(block, in_class)


def source_files() -> List[Path]:
    files = [p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))]
    assert files, f"no Python files under {PACKAGES} in {ROOT}"
    return files


def annotation_offenders(files: List[Path]) -> Tuple[List[str], int]:
    offenders, total = [], 0
    for path in files:
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for fn, in_class in public_functions(tree.body):
            total += 1
            missing = unannotated(fn, in_class)
            if missing:
                offenders.append(f"{path.relative_to(ROOT)}:{fn.lineno}:{fn.name} (no annotation on "
                                 f"{', '.join(missing)})")
    return offenders, total


def test_every_public_function_has_complete_annotations():
    offenders, total = annotation_offenders(source_files())
    assert total > 100, f"the scan found only {total} public functions: is it reading the packages?"
    assert not offenders, (f"{len(offenders)} of {total} public functions lack annotations:\n"
                           + "\n".join(offenders))


def test_the_scan_sees_what_it_should(tmp_path):
    """The rule's own exemptions and catches, on a small file of known answers."""
    sample = tmp_path / "sample.py"
    sample.write_text(
        "from numba import njit\n"
        "def bare(x): pass\n"                                     # caught: x, return
        "def full(x: int, *a: int, **k: int) -> None: pass\n"     # fine
        "def args(x: int, *a, **k) -> None: pass\n"               # caught: *a, **k
        "def _private(x): pass\n"                                 # exempt: private
        "@njit(cache=True)\n"
        "def kernel(x): pass\n"                                   # exempt: jitted
        "def outer() -> None:\n"
        "    def inner(y): pass\n"                                # exempt: nested
        "class C:\n"
        "    def method(self, y: int) -> int: pass\n"             # fine: self needs none
        "    def open_method(self, y): pass\n"                    # caught: y, return
        "    @staticmethod\n"
        "    def static(y) -> None: pass\n"                       # caught: y (no self)
        "if True:\n"
        "    def guarded(z) -> None: pass\n",                     # caught: z
        encoding="utf-8")
    tree = ast.parse(sample.read_text(encoding="utf-8"))
    found = {fn.name: unannotated(fn, in_class) for fn, in_class in public_functions(tree.body)}
    assert found == {"bare": ["x", "return"], "full": [], "args": ["*a", "**k"], "outer": [], "method": [],
                     "open_method": ["y", "return"], "static": ["y"], "guarded": ["z"]}


def test_contour_gym_has_few_loose_modules():
    loose = sorted(p.name for p in (ROOT / "contour_gym").glob("*.py") if p.name not in ENTRY_MODULES)
    assert len(loose) <= MAX_LOOSE_MODULES, (
        f"contour_gym/ holds {len(loose)} loose modules beside {', '.join(ENTRY_MODULES)} (at most "
        f"{MAX_LOOSE_MODULES}): {', '.join(loose)}; put new code in a subpackage (docs/architecture.md)")


def test_readme_is_a_short_front_page():
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= README_MAX_LINES, (
        f"README.md has {len(lines)} lines (at most {README_MAX_LINES}): move detail into docs/")
    first_python = next((i for i, line in enumerate(lines, 1) if line.strip().lower().startswith("```python")),
                        None)
    assert first_python is not None, "README.md has no ```python block"
    assert first_python <= README_FIRST_PYTHON_BY, (
        f"README.md's first ```python block opens on line {first_python} (by line {README_FIRST_PYTHON_BY})")
