"""The packages' public names resolve, and the libraries never import the application or pybullet."""

import ast
from pathlib import Path

import pytest

import perception
import planning

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", planning.__all__)
def test_planning_exports_resolve(name):
    assert getattr(planning, name) is not None


def test_unknown_planning_name_is_an_attribute_error():
    with pytest.raises(AttributeError):
        planning.NoSuchThing  # noqa: B018


@pytest.mark.parametrize("name", perception.__all__)
def test_perception_exports_resolve(name):
    assert getattr(perception, name) is not None


@pytest.mark.parametrize("package", ["planning", "perception"])
def test_library_layers_do_not_import_megapick_or_pybullet(package):
    offenders = []
    for path in sorted((REPO / package).rglob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            offenders += [
                f"{path.relative_to(REPO)}: {n}" for n in names if n.split(".")[0] in ("megapick", "pybullet")
            ]
    assert offenders == []
