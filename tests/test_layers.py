"""The import graph points one way (README, "Layout"): a test that reads every module's imports.

Layers, bottom to top: the helpers (``errors``, ``hardware``, ``io``, ``parallel``, ``registry``, ``specs``, ``stats``); ``go`` and ``models``
(neither imports the other); ``data``; ``eval``; ``agent``; ``train``; ``robot``; the CLI. A module may
import its own layer and the ones below, at the top of the file; inside a function only with a reason
(``LAZY_MODULES``, or a ``# lazy:`` comment).
"""

import ast
from pathlib import Path

import videoworld

ROOT = Path(videoworld.__file__).parent
LAYER = {"errors": 0, "hardware": 0, "io": 0, "parallel": 0, "registry": 0, "specs": 0, "stats": 0, "go": 1, "models": 1, "data": 2, "eval": 3,
         "agent": 4, "pretrained": 4, "train": 5, "robot": 6, "cli": 7, "cli_gobench": 7, "cli_robot": 7, "cli_train": 7, "": 7}
# The CLI imports each command's modules inside the command, so that commands which need no torch
# (engines, elo, match and gtp with an engine, --help) start without its ~1.4 s import; anywhere else a
# function-local import of the project's own modules needs a "# lazy: <reason>" comment on its line.
LAZY_MODULES = {"videoworld.cli", "videoworld.cli_gobench", "videoworld.cli_robot", "videoworld.cli_train"}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path) -> list[tuple[str, bool]]:
    """The project modules ``path`` imports, each with whether the import sits inside a function."""
    tree = ast.parse(path.read_text())
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    local = {id(n) for f in ast.walk(tree) if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
             for n in ast.walk(f) if isinstance(n, (ast.Import, ast.ImportFrom))}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            targets = [target]
        elif isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        else:
            continue
        out += [(t, id(node) in local) for t in targets if t == "videoworld" or t.startswith("videoworld.")]
    return out


def local_project_imports(path: Path) -> list[tuple[str, int]]:
    """(module, line) of every import of a project module inside a function of ``path``."""
    tree = ast.parse(path.read_text())
    out = []
    for f in ast.walk(tree):
        if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for n in ast.walk(f):
                if isinstance(n, ast.ImportFrom) and (n.level or (n.module or "").startswith("videoworld")):
                    out.append((n.module or "", n.lineno))
                elif isinstance(n, ast.Import) and any(a.name.startswith("videoworld") for a in n.names):
                    out.append((n.names[0].name, n.lineno))
    return sorted(set(out), key=lambda x: x[1])


def graph() -> dict[str, list[tuple[str, bool]]]:
    return {module_name(p): imports(p) for p in sorted(ROOT.rglob("*.py"))}


def layer_of(module: str) -> tuple[str, int]:
    top = module.split(".")[1] if module.count(".") else ""
    if top not in LAYER:
        raise AssertionError(f"{module}: package {top!r} has no layer; add it to LAYER (and README's layout)")
    return top, LAYER[top]


def upward_imports() -> set[tuple[str, str]]:
    bad = set()
    for mod, targets in graph().items():
        top, lv = layer_of(mod)
        for t, _ in targets:
            ttop, tlv = layer_of(t)
            if ttop != top and (tlv > lv or (lv == tlv == 1)):  # go and models do not import each other
                bad.add((mod, f"videoworld.{ttop}" if ttop else "videoworld"))
    return bad


def test_imports_point_down_the_layers():
    assert not upward_imports(), f"upward imports: {sorted(upward_imports())}"


def test_function_local_imports_of_the_project_say_why():
    unexplained = []
    for path in sorted(ROOT.rglob("*.py")):
        if module_name(path) in LAZY_MODULES:
            continue
        lines = path.read_text().splitlines()
        for _, line in local_project_imports(path):
            if "# lazy:" not in lines[line - 1]:
                unexplained.append(f"{path.relative_to(ROOT.parent)}:{line}")
    assert not unexplained, f"function-local imports without a '# lazy:' reason: {unexplained}"


def test_the_cli_reason_holds_engines_start_without_torch():
    import subprocess
    import sys

    code = "import sys; from videoworld.cli import main; main(['engines', '--json']); print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "False"


def test_no_import_cycles_between_modules():
    edges = {m: {t for t, _ in ts if t != m} for m, ts in graph().items()}
    edges = {m: {t for t in ts if t in edges} for m, ts in edges.items()}  # modules, not names in them
    state: dict[str, int] = {}

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for t in sorted(edges[m]):
            if state.get(t) == 1:
                raise AssertionError("import cycle: " + " -> ".join(path[path.index(t):] + [m, t]) if t in path
                                     else f"import cycle through {m} -> {t}")
            if t not in state:
                visit(t, path + [m])
        state[m] = 2

    for m in sorted(edges):
        if m not in state:
            visit(m, [])


def test_nothing_imports_the_cli():
    users = {m for m, ts in graph().items() for t, _ in ts
             if t.split(".")[1:2] and t.split(".")[1].startswith("cli") and not m.split(".")[-1].startswith("cli")}
    assert not users, f"the CLI is the top layer; imported by {sorted(users)}"
