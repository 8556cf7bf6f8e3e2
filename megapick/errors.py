"""The application's exception root. Every error a user can cause is a ``MegapickError``."""

from __future__ import annotations

import reprlib


class MegapickError(Exception):
    """Root of megapick's errors: the CLI prints these as one clear line and exits non-zero."""


#: An error shows at most this many characters of the bad value and of the field (a file may hold any
#: amount there), and of the problem.
SHOWN_VALUE = 120
SHOWN_PROBLEM = 400

_SHORT = reprlib.Repr()  # Python 3.11's Repr takes no settings in its constructor
_SHORT.maxlevel, _SHORT.maxlist, _SHORT.maxdict, _SHORT.maxstring, _SHORT.maxlong = 3, 6, 6, 80, 40


def shown(value: object) -> str:
    """The value as an error shows it: its repr, a few levels and items deep, on one line, cut to
    ``SHOWN_VALUE`` characters."""
    try:
        text = _SHORT.repr(value)
    except ValueError:  # an integer too long for repr
        return "an integer of more than 4300 digits"
    return _cut(text, SHOWN_VALUE)


def _cut(text: str, limit: int) -> str:
    text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)  # newlines, controls escaped
    return text if len(text) <= limit else f"{text[: limit - 5]}[...]"


class ScenarioError(MegapickError):
    """A scenario YAML is invalid: names the file, the field and the bad value (cut to a readable length)."""

    def __init__(self, file: str, field: str, value: object, problem: str) -> None:
        self.file, self.field, self.value, self.problem = str(file), field, value, problem
        field_text, problem_text = _cut(field, SHOWN_VALUE), _cut(problem, SHOWN_PROBLEM)
        super().__init__(f"{file}: field '{field_text}': {problem_text} (got {shown(value)})")


class AssetError(MegapickError):
    """A file the project needs (URDF, weights, mesh) is missing or unreadable."""
