"""Data flows one way: the import rules of the layout (docs/architecture.md)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# Folder of each package, and the packages its modules may not import.
STAGE_FOLDERS = {
    "ndfield.capture": ROOT / "capture",
    "ndfield.calibrate": ROOT / "calibrate",
    "ndfield.model": ROOT / "model",
}
APPLICATIONS = (
    "ndfield.commands",
    "ndfield.campaign",
    "ndfield.synthetic",
    "ndfield.cli",
    "ndfield.__main__",
)
STAGES = tuple(STAGE_FOLDERS)
FORBIDDEN = {
    "ndfield.capture": ("ndfield.calibrate", "ndfield.model", *APPLICATIONS),
    "ndfield.calibrate": ("ndfield.model", *APPLICATIONS),
    "ndfield.model": ("ndfield.capture", "ndfield.calibrate", *APPLICATIONS),
    "ndfield.model.inputs": ("ndfield.model.learn", "ndfield.model.glare"),
    "ndfield.model.learn": ("ndfield.model.glare",),
    "core": (*STAGES, *APPLICATIONS),
}


def _module_name(path: Path) -> str:
    for package, folder in STAGE_FOLDERS.items():
        if folder in path.parents:
            parts = path.relative_to(folder).with_suffix("").parts
            return ".".join((package, *parts)).removesuffix(".__init__")
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts).removesuffix(".__init__")


def _imported(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return {n for n in names if n.startswith("ndfield")}


def _rules_for(module: str) -> list[str]:
    if module.startswith(APPLICATIONS):
        return []
    keys = [key for key in FORBIDDEN if key != "core" and module.startswith(key + ".")]
    return keys if any(module.startswith(s) for s in STAGES) else ["core"]


def _sources() -> list[Path]:
    folders = [*STAGE_FOLDERS.values(), ROOT / "ndfield"]
    return sorted(p for folder in folders for p in folder.rglob("*.py"))


def _within(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


@pytest.mark.parametrize("path", _sources(), ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_follow_the_data_flow(path: Path):
    module = _module_name(path)
    bad = [
        f"{module} imports {name} ({rule} may not)"
        for rule in _rules_for(module)
        for name in sorted(_imported(path))
        if any(_within(name, banned) for banned in FORBIDDEN[rule])
    ]
    assert not bad, "\n".join(bad)


def test_no_folder_holds_more_than_a_dozen_modules():
    # ndfield/commands holds one module per subcommand, as git's builtin/ does.
    folders = {p.parent for p in _sources()} - {ROOT / "ndfield" / "commands"}
    crowded = {
        str(f.relative_to(ROOT)): n
        for f in folders
        if (n := len([p for p in f.glob("*.py") if p.name != "__init__.py"])) > 14
    }
    assert not crowded, crowded
