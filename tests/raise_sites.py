"""Where the package raises ``InputError``, and which of those lines the test suite reaches.

Run (from the checkout's root)::

    pip install coverage
    python -m coverage run --source=rotrack,tracker,calibration,analysis -m pytest -q
    python -m tests.raise_sites            # reads .coverage; lists the raise sites no test executed

A raise site is a ``raise`` statement whose exception is made by
``InputError(...)``, by a function of the same module annotated
``-> InputError`` (``_bad``, ``_invalid`` ...), or is a name assigned from
one of those in the same function (``bad = InputError(...)`` ... ``raise
bad``).  Lines reached only inside subprocesses the tests start (``python
-m rotrack ...``) count as not reached: coverage does not follow them here.
"""

from __future__ import annotations

import argparse
import ast
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE_DIRS = ("rotrack", "tracker", "calibration", "analysis")


@dataclass(frozen=True)
class RaiseSite:
    path: str     # relative to the checkout
    line: int
    function: str
    text: str     # the raise statement's first line, stripped

    def __str__(self) -> str:
        return f"{self.path}:{self.line} ({self.function}): {self.text}"


def _makers(tree: ast.Module) -> set[str]:
    """Names of the module's functions annotated to return InputError."""
    out = {"InputError"}
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.returns is not None:
            if ast.unparse(node.returns).split(".")[-1] == "InputError":
                out.add(node.name)
    return out


def _call_name(node: ast.AST) -> str | None:
    if isinstance(node, ast.Call):
        f = node.func
        if isinstance(f, ast.Name):
            return f.id
        if isinstance(f, ast.Attribute):
            return f.attr
    return None


def raise_sites(root: Path = ROOT) -> list[RaiseSite]:
    """Every InputError raise site of the package's modules."""
    sites: list[RaiseSite] = []
    for folder in PACKAGE_DIRS:
        for path in sorted((root / folder).glob("*.py")):
            src = path.read_text(encoding="utf-8")
            tree = ast.parse(src, filename=str(path))
            makers = _makers(tree)
            lines = src.splitlines()

            def visit(node: ast.AST, func: str, bound: set[str]) -> None:
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    names = set()
                    for sub in ast.walk(node):
                        if isinstance(sub, ast.Assign) and _call_name(sub.value) in makers:
                            names |= {t.id for t in sub.targets if isinstance(t, ast.Name)}
                    for child in node.body:
                        visit(child, node.name, names)
                    return
                if isinstance(node, ast.Raise) and node.exc is not None:
                    exc = node.exc
                    if _call_name(exc) in makers or (isinstance(exc, ast.Name) and exc.id in bound):
                        sites.append(RaiseSite(str(path.relative_to(root)), node.lineno, func,
                                               lines[node.lineno - 1].strip()))
                for child in ast.iter_child_nodes(node):
                    visit(child, func, bound)

            visit(tree, "<module>", set())
    return sites


def unreached(sites: list[RaiseSite], data_file: Path) -> list[RaiseSite]:
    """The sites whose line the coverage data never saw executed."""
    import coverage

    cov = coverage.Coverage(data_file=str(data_file))
    cov.load()
    data = cov.get_data()
    executed = {}
    for f in data.measured_files():
        executed[Path(f).resolve()] = set(data.lines(f) or ())
    out = []
    for s in sites:
        seen = executed.get((ROOT / s.path).resolve(), set())
        if s.line not in seen:
            out.append(s)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=ROOT / ".coverage", help="coverage data file")
    ap.add_argument("--all", action="store_true", help="list every raise site, reached or not")
    args = ap.parse_args(argv)
    sites = raise_sites()
    if args.all:
        print("\n".join(map(str, sites)))
        return 0
    if not args.data.exists():
        print(f"{args.data}: no coverage data; run the suite under coverage first (see the docstring)", file=sys.stderr)
        return 2
    missing = unreached(sites, args.data)
    print(f"{len(sites)} InputError raise sites, {len(sites) - len(missing)} reached by the tests, "
          f"{len(missing)} not:")
    print("\n".join(map(str, missing)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
