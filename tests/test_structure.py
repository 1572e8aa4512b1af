"""The shape of the library, checked on its source: what `lint-imports` and `ruff` (run by `make lint`)
do not cover. Files and functions stay short enough to read, the root stays small, and the tests
mirror the packages."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LIBRARY = ROOT / "dexbev"
MAX_FILE_LINES = 400
MAX_FUNCTION_LINES = 80
MAX_ROOT_MODULES = 12


def _sources() -> list[Path]:
    return sorted(LIBRARY.rglob("*.py"))


def test_no_library_file_is_over_400_lines():
    long = {str(p.relative_to(ROOT)): n for p in _sources() if (n := len(p.read_text().splitlines())) > MAX_FILE_LINES}
    assert not long, f"split these along their seams: {long}"


def test_no_library_function_is_over_80_lines():
    long = {}
    for path in _sources():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                if (n := node.end_lineno - node.lineno + 1) > MAX_FUNCTION_LINES:
                    long[f"{path.relative_to(ROOT)}:{node.lineno} {node.name}"] = n
    assert not long, f"split these functions: {long}"


def test_the_root_holds_at_most_12_loose_modules():
    loose = sorted(p.stem for p in LIBRARY.glob("*.py") if p.name != "__init__.py")
    assert len(loose) <= MAX_ROOT_MODULES, f"{len(loose)} modules at dexbev/ root: {loose}"


def test_every_library_package_has_its_test_folder():
    packages = sorted(p.parent.name for p in LIBRARY.glob("*/__init__.py"))
    missing = [name for name in packages if not (ROOT / "tests" / name).is_dir()]
    assert not missing, f"tests/ mirrors dexbev/: no tests/<package>/ for {missing}"
