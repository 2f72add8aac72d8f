"""The layout holds: stages side by side above the runtime and the contract, tools above the stages.

Read from the source with `ast` (nothing is imported): each module's absolute imports of antnav
code, mapped to the part of the tree they belong to.
"""
from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
STAGES = {"lidar", "motor", "odometry", "perception", "mapper", "subgoal", "planner", "sim", "recorder"}
SHARED = {"runtime", "common"}
# modules of a stage that do transport or file I/O themselves: the runtime does it for the rest
TRANSPORT_IMPORTS = re.compile(r"^(zenoh|mcap|msgpack)(\.|$)")


def modules() -> list[tuple[str, Path]]:
    """(part, path): part is 'messages', 'services/<pkg>' or 'antnav'."""
    out = []
    for path in sorted((REPO / "messages").rglob("*.py")):
        out.append(("messages", path))
    for path in sorted((REPO / "services").rglob("*.py")):
        rel = path.relative_to(REPO / "services").parts
        out.append((f"services/{rel[0]}" if len(rel) > 1 else "services", path))
    for path in sorted((REPO / "antnav").rglob("*.py")):
        out.append(("antnav", path))
    return out


def imports(path: Path) -> list[str]:
    names = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.append(node.module)
    return names


def part_of(module: str) -> str | None:
    """The part of the tree an absolute import names (None for third-party modules)."""
    parts = module.split(".")
    if parts[0] != "antnav":
        return None
    if len(parts) >= 2 and parts[1] == "messages":
        return "messages"
    if len(parts) >= 3 and parts[1] == "services":
        return f"services/{parts[2]}"
    if len(parts) == 2 and parts[1] == "services":
        return "services"
    return "antnav"


def graph() -> dict[str, set[str]]:
    edges: dict[str, set[str]] = {}
    for part, path in modules():
        for name in imports(path):
            dst = part_of(name)
            if dst is not None and dst != part:
                edges.setdefault(part, set()).add(dst)
    return edges


def test_no_module_imports_the_repository_folders_by_their_bare_names():
    bare = [(str(p.relative_to(REPO)), n) for _part, p in modules() for n in imports(p)
            if n.split(".")[0] in ("services", "messages")]
    assert bare == []  # installed as antnav.services and antnav.messages; the bare names do not exist


def test_the_contract_imports_nothing_of_the_stack():
    assert graph().get("messages", set()) == set()


def test_runtime_and_common_import_no_stage():
    edges = graph()
    for shared in SHARED:
        assert edges.get(f"services/{shared}", set()) <= {"messages", "services/runtime", "services/common"}, shared


@pytest.mark.parametrize("stage", sorted(STAGES))
def test_a_stage_imports_only_itself_the_shared_pieces_and_the_contract(stage):
    assert graph().get(f"services/{stage}", set()) <= {"messages", "services/runtime", "services/common"}


def test_every_services_package_is_a_stage_or_shared():
    packages = {p.name for p in (REPO / "services").iterdir() if (p / "__init__.py").exists()}
    assert packages <= STAGES | SHARED


def test_stage_algorithms_leave_transport_to_the_runtime():
    offenders = [str(p.relative_to(REPO)) for part, p in modules() if part.startswith("services/")
                 and part != "services/runtime" and any(TRANSPORT_IMPORTS.match(n) for n in imports(p))]
    assert offenders == []


def test_every_package_is_installed():
    text = (REPO / "pyproject.toml").read_text()
    listed = set(re.findall(r'^\s*"(antnav(?:\.[\w.]+)?)",$', text, re.M))
    found = set()
    for base, name in (("antnav", "antnav"), ("services", "antnav.services"), ("messages", "antnav.messages")):
        for init in (REPO / base).rglob("__init__.py"):
            rel = init.parent.relative_to(REPO / base).parts
            found.add(".".join((name, *rel)))
    assert found <= listed, sorted(found - listed)


def test_the_suites_longest_first_list_names_files_that_exist():
    from tests.conftest import LONGEST_FIRST, REPO

    missing = [path for path in LONGEST_FIRST if not (REPO / path).is_file()]
    assert not missing, f"tests/conftest.py LONGEST_FIRST names files that are gone: {missing}"
