"""The code's shape, checked rather than claimed: short functions, and a README layout table that
names every package of the tree, the files it mentions, and the layers of the import contracts
in pyproject.toml (which `lint-imports` enforces in CI)."""

import ast
import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "efgcut"
#: A function longer than this does several jobs: split it into named steps.
MAX_FUNCTION_LINES = 80


def _functions():
    for path in sorted(SRC.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                yield path.relative_to(ROOT), node


def test_no_function_in_src_is_longer_than_80_lines():
    long = [
        f"{path}:{node.lineno} {node.name} ({node.end_lineno - node.lineno + 1} lines)"
        for path, node in _functions()
        if node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES
    ]
    assert not long, "split these into named steps:\n" + "\n".join(long)


def _layout_rows() -> list[tuple[int, list[str], str]]:
    """(layer, packages, job) of each row of the README's layout table."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("\n## Layout\n", 1)[1].split("\n## ", 1)[0]
    rows = []
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 3 and cells[0].isdigit():
            rows.append((int(cells[0]), re.findall(r"`(efgcut(?:\.\w+)?)`", cells[1]), cells[2]))
    return rows


def _tree() -> set[str]:
    """The top-level packages and public modules of efgcut, and efgcut itself."""
    return {"efgcut"} | {
        f"efgcut.{p.stem}"
        for p in SRC.iterdir()
        if ((p / "__init__.py").exists() or p.suffix == ".py") and not p.name.startswith("_")
    }


def test_the_readme_layout_table_names_every_package_and_module_of_the_tree():
    listed = {name for _, names, _ in _layout_rows() for name in names}
    tree = _tree()
    assert listed == tree, f"in the tree, not in the README: {sorted(tree - listed)}; " + (
        f"in the README, not in the tree: {sorted(listed - tree)}"
    )


def test_the_files_the_layout_table_names_exist():
    for _, names, job in _layout_rows():
        package = SRC / names[0].removeprefix("efgcut").lstrip(".").replace(".", "/")
        for name in re.findall(r"`(\w+(?:\.py|/))`", job):
            assert (package / name.rstrip("/")).exists(), f"{names[0]}: the README names {name}, which is not there"


def test_the_layout_table_layers_are_the_import_contracts_layers():
    contracts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]
    layers = next(c for c in contracts if c["id"] == "layers")["layers"]
    level = {
        f"efgcut.{name.strip()}": len(layers) - i for i, layer in enumerate(layers) for name in re.split(r"[|:]", layer)
    }
    for row_layer, names, _ in _layout_rows():
        for name in names:
            if name != "efgcut":  # the package's own __init__ re-exports the API
                assert level.get(name) == row_layer, f"{name}: README layer {row_layer}, contract {level.get(name)}"
