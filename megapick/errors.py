"""The application's exception root. Every error a user can cause is a ``MegapickError``."""

from __future__ import annotations


class MegapickError(Exception):
    """Root of megapick's errors: the CLI prints these as one clear line and exits non-zero."""


class ScenarioError(MegapickError):
    """A scenario YAML is invalid: names the file, the field and the bad value."""

    def __init__(self, file: str, field: str, value: object, problem: str) -> None:
        self.file, self.field, self.value, self.problem = str(file), field, value, problem
        super().__init__(f"{file}: field '{field}': {problem} (got {value!r})")


class AssetError(MegapickError):
    """A file the project needs (URDF, weights, mesh) is missing or unreadable."""
