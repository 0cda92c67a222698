"""The layers of src/motionbase (docs/architecture.md): every import runs down, none hides in a function.

The layers, from the bottom: the compiled binding (``_kernels``, ``_live``, ``_mpc``), ``core``, ``studies``,
``outputs``, the package's face (``motionbase``: the public names, ``motionbase.simulate``,
``motionbase.bode``, ``motionbase.export_fmu``, ...), ``apps``. A module imports only from its own layer
or those below, the graph has no circle, and project modules are imported at the top of a module, never
in a function. The face names outputs too, so it sits above them and below the apps. Start-up
follows: the core imports NumPy and nothing heavier, and neither ``import motionbase`` nor
``--version`` and ``--help`` load a numerical library beyond it.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "motionbase"
LAYERS = ("binding", "core", "studies", "outputs", "face", "apps")
HEAVY = ("scipy", "matplotlib", "pandas", "plotly", "control", "jsbsim", "distributed", "pyarrow", "tqdm")


def modules() -> dict[str, Path]:
    found = {
        "motionbase._kernels": PACKAGE / "_kernels.pyi",
        "motionbase._live": PACKAGE / "_live.pyi",
        "motionbase._mpc": PACKAGE / "_mpc.pyi",
    }
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def layer(module: str) -> int:
    parts = module.split(".")
    if len(parts) == 1:
        return LAYERS.index("face")  # motionbase: names the core, the studies and the outputs
    if parts[1] in ("_kernels", "_live", "_mpc"):
        return LAYERS.index("binding")
    if parts[1] == "__main__":
        return LAYERS.index("apps")
    return LAYERS.index(parts[1])


def imports(known: dict[str, Path]) -> list[tuple[str, str, bool]]:
    """(importer, imported, inside a function) for every import of a project module."""
    edges = []
    for module, path in known.items():
        if path.suffix == ".pyi":
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        top = {id(node) for node in tree.body}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                subs = [f"{node.module}.{alias.name}" for alias in node.names]
                names = [s for s in subs if s in known] + ([node.module] if any(s not in known for s in subs) else [])
            else:
                continue
            local = id(node) not in top and not (isinstance(node, ast.ImportFrom) and _type_checking(tree, node))
            edges += [(module, name, local) for name in names if name in known and name != module]
    return edges


def _type_checking(tree: ast.Module, node: ast.AST) -> bool:
    return any(
        isinstance(block, ast.If) and ast.unparse(block.test) == "TYPE_CHECKING" and node in ast.walk(block)
        for block in tree.body
    )


def test_every_import_runs_down_a_layer_or_stays_in_it():
    up = [(a, b) for a, b, _ in imports(modules()) if layer(b) > layer(a)]
    assert up == []


def test_no_project_module_is_imported_inside_a_function():
    local = {(a, b) for a, b, inside in imports(modules()) if inside}
    assert local == set()


def test_the_import_graph_has_no_circle():
    graph: dict[str, set[str]] = {}
    for a, b, _ in imports(modules()):
        graph.setdefault(a, set()).add(b)
    state: dict[str, int] = {}  # 1 on the path, 2 done

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            assert state.get(nxt) != 1, " -> ".join([*path, node, nxt])
            if nxt not in state:
                visit(nxt, [*path, node])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [])


def test_the_checks_can_fail():
    assert layer("motionbase.outputs.tables") > layer("motionbase.core.simulate")  # core -> outputs is up
    assert layer("motionbase.apps.cli.common") > layer("motionbase")
    assert layer("motionbase") > layer("motionbase.outputs.fmu")  # the face names outputs: they may not import it
    assert {"scipy", "numpy"} <= loaded("import scipy.signal")  # what the start-up tests look for shows


LOADED = (
    "import sys, json\ntry:\n    exec({run!r})\nexcept SystemExit:\n    pass\nprint(json.dumps(sorted(sys.modules)))"
)


def loaded(run: str) -> set[str]:
    """The top-level packages loaded by a fresh interpreter that runs ``run``."""
    out = subprocess.run([sys.executable, "-c", LOADED.format(run=run)], capture_output=True, text=True, check=True)
    return {name.split(".")[0] for name in json.loads(out.stdout.splitlines()[-1])}


@pytest.mark.parametrize(
    "run",
    [
        "import motionbase",
        "import motionbase.apps.cli",
        "from motionbase.apps.cli import main; main(['--version'])",
        "from motionbase.apps.cli import main; main(['simulate', '--help'])",
        "from motionbase.apps.cli import main; main(['cue', '--help'])",
        "from motionbase.apps.cli import main; main(['live', '--help'])",
    ],
)
def test_start_up_loads_nothing_heavier_than_numpy(run):
    assert loaded(run) & set(HEAVY) == set()


def test_mb_cue_loads_the_cueing_study_on_first_use():
    assert "scipy" not in loaded("import motionbase as mb; mb.cue")  # named, not run: SciPy waits for a cue
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        import motionbase

        motionbase.nothing  # noqa: B018


def test_mb_linearize_loads_the_linear_study_on_first_use():
    names = loaded("import motionbase as mb; mb.linearize")
    assert "control" not in names and "scipy" not in names  # named, not run: python-control waits for a model
    assert "motionbase" in names
