"""The layout stays readable: imports inside bed2d/ run one way, and every study has a folder of its own with a
README that names the docs it writes and the command that rebuilds them."""

import ast
import re
from graphlib import CycleError, TopologicalSorter
from pathlib import Path

from conftest import EXPERIMENTS, STUDIES

ROOT = Path(__file__).parents[1]
PACKAGE = ROOT / "bed2d"


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def runtime_imports(tree: ast.AST):
    """Every import statement, at module level or in a function, but those under ``if TYPE_CHECKING:``."""
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            continue
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        yield from runtime_imports(node)


def bed2d_import_graph() -> dict[str, set[str]]:
    """Module -> the bed2d modules it imports (a package's __init__ by its package's name; a name imported
    from a package that is a module of its own counts as that module)."""
    modules = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        deps = set()
        for node in runtime_imports(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                deps |= {a.name for a in node.names if a.name in modules}
                continue
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([node.module] if node.module else []))
            for alias in node.names:
                target = f"{base}.{alias.name}"
                if target in modules:
                    deps.add(target)
                elif base in modules:
                    deps.add(base)
        graph[name] = deps - {name}
    return graph


def test_the_import_graph_finds_the_imports_it_should():
    graph = bed2d_import_graph()
    assert "bed2d.spec" in graph["bed2d.spec_toml"] and "bed2d.record" in graph["bed2d.sim.drop"]
    assert "bed2d.shapes" in graph["bed2d.sim.drop"]  # `from .. import shapes`: the module, not the package


def test_no_runtime_import_circle_inside_bed2d():
    """Dependencies run one way: no chain of imports (lazy ones inside functions included; type-only ones
    under TYPE_CHECKING left out) leads from a module back to itself."""
    try:
        TopologicalSorter(bed2d_import_graph()).prepare()
    except CycleError as exc:
        raise AssertionError(f"import circle: {' -> '.join(exc.args[1])}") from None


def test_every_study_has_a_folder_with_its_entry_point_and_a_readme_that_names_existing_docs():
    folders = sorted(p for p in STUDIES.iterdir() if p.is_dir() and p.name != "__pycache__")
    assert len(folders) >= 8
    index = (STUDIES / "README.md").read_text()
    for folder in folders:
        assert (folder / "run.py").is_file() and (folder / "__init__.py").is_file(), folder.name
        readme = (folder / "README.md").read_text()
        assert f"python experiments/studies/{folder.name}/" in readme, folder.name  # the command that rebuilds
        docs = re.findall(r"docs/[\w/]+\.(?:csv|md|png)", readme)
        assert docs, folder.name
        for path in docs:
            assert (ROOT / path).is_file(), f"{folder.name}/README.md: {path}"
        assert f"[{folder.name}/]({folder.name}/)" in index, folder.name
    assert not [p for p in STUDIES.glob("*.py")], "a study's script belongs in its folder"
    assert not [p for p in EXPERIMENTS.iterdir() if p.is_dir() and p.name not in ("studies", "output", "__pycache__")]
