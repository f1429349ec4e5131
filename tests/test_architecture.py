"""masp's folders are its layers (docs/architecture.md): a module imports only from its own room and the floors
below it, there is no import circle, and no file or folder outgrows a reader. Read from the source with ``ast``
(imports inside functions count too), so nothing is imported here."""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "masp"

# The floors, bottom to top. A room (a package or a module) may import its own modules and any room on a lower
# floor, never one on its own floor or above. A new room is placed here, or the test fails.
LAYERS = (
    ("masp.data", "masp.core"),
    ("masp.networks",),
    ("masp.demand",),
    ("masp.envs",),
    ("masp.algos.darp",),
    ("masp.algos.planners",),
    ("masp.algos.cloning", "masp.algos.value"),
    ("masp.algos.sb3",),
    ("masp.algos.gail", "masp.algos.ippo", "masp.algos.mappo"),
    ("masp.algos.rllib",),
    ("masp.eval",),
    ("masp.train", "masp.reproduce"),
    ("masp.sweep",),
    ("masp.cli",),
)
# Package faces: no code of their own (``masp`` holds the version), so they import nothing and anyone may
# import them; a face is its own module only, not a room for what lies under it.
FACES = ("masp", "masp.algos")
FLOOR = {face: -1 for face in FACES} | {room: floor for floor, rooms in enumerate(LAYERS) for room in rooms}
MAX_LINES = 600
MAX_MODULES = 12  # modules directly in one folder, __init__ aside


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(path): path for path in sorted(PACKAGE.rglob("*.py"))}


def type_checking_only(tree: ast.Module) -> set[ast.AST]:
    """The imports under ``if TYPE_CHECKING:``, which never run."""
    return {
        node
        for block in tree.body
        if isinstance(block, ast.If) and isinstance(block.test, ast.Name) and block.test.id == "TYPE_CHECKING"
        for node in ast.walk(block)
    }


def imports_of(name: str) -> set[str]:
    """The masp modules ``name`` imports (``from pkg import sub`` counts as importing ``pkg.sub``)."""
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    tree = ast.parse(path.read_text(), str(path))
    skipped = type_checking_only(tree)
    found = set()
    for node in ast.walk(tree):
        if node in skipped:
            continue
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([node.module] if node.module else [])])
            for alias in node.names:
                found.add(f"{base}.{alias.name}" if f"{base}.{alias.name}" in MODULES else base)
    return {m for m in found if m == "masp" or m.startswith("masp.")}


GRAPH = {name: imports_of(name) for name in MODULES}


def room_of(name: str) -> str | None:
    """The room ``name`` belongs to: the longest room it is or lies in (a face only as itself)."""
    if name in FACES:
        return name
    rooms = [room for room in FLOOR if room not in FACES and (name == room or name.startswith(room + "."))]
    return max(rooms, key=len) if rooms else None


def test_every_module_lies_in_a_room_of_the_layer_order():
    assert [name for name in MODULES if room_of(name) is None] == []


def test_imports_only_go_down_the_floors():
    upward = []
    for name, targets in GRAPH.items():
        room = room_of(name)
        for target in targets:
            other = room_of(target)
            if other != room and FLOOR[other] >= FLOOR[room]:
                upward.append(f"{name} -> {target} (floor {FLOOR[room]} -> {FLOOR[other]})")
    assert upward == []


def test_package_faces_import_nothing():
    assert {face: GRAPH[face] for face in FACES if GRAPH[face]} == {}


def test_no_import_circle():
    """Tarjan's strongly connected components over the module graph: each must be one module."""
    index, low, stack, on_stack, circles = {}, {}, [], set(), []

    def visit(name: str) -> None:
        index[name] = low[name] = len(index)
        stack.append(name)
        on_stack.add(name)
        for target in sorted(GRAPH[name]):
            if target not in index:
                visit(target)
                low[name] = min(low[name], low[target])
            elif target in on_stack:
                low[name] = min(low[name], index[target])
        if low[name] == index[name]:
            component = []
            while not component or component[-1] != name:
                component.append(stack.pop())
                on_stack.discard(component[-1])
            if len(component) > 1:
                circles.append(sorted(component))

    for name in sorted(GRAPH):
        if name not in index:
            visit(name)
    assert circles == []


def test_no_source_file_outgrows_a_reader():
    sizes = {name: len(path.read_text().splitlines()) for name, path in MODULES.items()}
    assert {name: lines for name, lines in sizes.items() if lines > MAX_LINES} == {}


def test_no_folder_holds_more_than_a_dozen_modules():
    per_folder = defaultdict(list)
    for path in MODULES.values():
        if path.name != "__init__.py":
            per_folder[str(path.parent.relative_to(ROOT))].append(path.name)
    assert {folder: len(names) for folder, names in per_folder.items() if len(names) > MAX_MODULES} == {}


def test_the_layer_order_catches_an_upward_import():
    """The check itself: the env importing a planner would be an arrow up."""
    assert FLOOR[room_of("masp.envs.shuttle.env")] < FLOOR[room_of("masp.algos.planners.registry")]
    assert room_of("masp.algos.mappo.fleet") == "masp.algos.mappo" and room_of("masp.algos.new_learner") is None
