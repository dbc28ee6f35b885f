"""The package's type hints (it ships py.typed): mypy accepts the package and a user's
annotated code against its public names (tests/data/typed_use.py), and the names a type
checker sees in ``hopperlab/__init__.py`` are the ones it imports lazily at run time."""

import ast
import subprocess
import sys
from pathlib import Path

import hopperlab

from guards import HANG

ROOT = Path(__file__).resolve().parent.parent


def test_mypy_accepts_the_package_and_a_typed_user():
    r = subprocess.run([sys.executable, "-m", "mypy", "--config-file", str(ROOT / "pyproject.toml"),
                        "src/hopperlab", "tests/data/typed_use.py"], cwd=ROOT, capture_output=True,
                       text=True, timeout=HANG)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.startswith("Success: no issues found")
    # a user's checker that takes only explicit re-exports (as mypy --strict does)
    r = subprocess.run([sys.executable, "-m", "mypy", "--config-file", str(ROOT / "pyproject.toml"),
                        "--no-implicit-reexport", "--follow-imports=silent",
                        "tests/data/typed_use.py"], cwd=ROOT, capture_output=True, text=True,
                       timeout=HANG)
    assert r.returncode == 0, r.stdout + r.stderr


def test_the_type_checkers_names_are_the_lazy_names():
    tree = ast.parse((ROOT / "src" / "hopperlab" / "__init__.py").read_text(encoding="utf-8"))
    [block] = [n for n in tree.body if isinstance(n, ast.If) and getattr(n.test, "id", "") == "_TYPE_CHECKING"]
    seen = {a.name: imp.module for imp in block.body for a in imp.names}
    lazy = {name: (where if isinstance(where, str) else where[0])
            for name, where in hopperlab._WHERE.items()}
    assert seen == lazy
    assert sorted(seen) == hopperlab.__all__
