"""Fuzzed scenario and design files: no traceback, every refusal names its file and field, no code runs."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from megapick.errors import SHOWN_VALUE, ScenarioError
from megapick.eval import file_fuzzer
from megapick.eval.file_fuzzer import FORMATS, MARKER, FileFuzzer, Outcome, base_documents, check_file, workspace

# derandomized: the same examples on every run and machine
FUZZ = settings(
    derandomize=True,
    database=None,
    deadline=None,
    max_examples=40,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

scalars = (
    st.none()
    | st.booleans()
    | st.integers(min_value=-(10**60), max_value=10**60)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=40)
)
trees = st.recursive(
    scalars,
    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=12) | st.integers(), kids, max_size=4),
    max_leaves=25,
)
KEYS = ("version", "name", "seed", "blocks", "random", "targets", "construction", "origin", "bricks", "camera")


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return workspace(tmp_path_factory.mktemp("fuzz"))


def _write(work: Path, text: str | bytes, name: str = "f.yaml") -> Path:
    path = work / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


def _assert_clean(check, fmt: str) -> None:
    assert check.ok, f"{fmt}: {check.error}"


@pytest.mark.parametrize("fmt", FORMATS)
@FUZZ
@given(tree=trees)
def test_random_documents_never_break(work, fmt, tree):
    check = check_file(fmt, _write(work, yaml.safe_dump(tree, allow_unicode=True)))
    _assert_clean(check, fmt)


@pytest.mark.parametrize("fmt", FORMATS)
@FUZZ
@given(data=st.data())
def test_shipped_documents_with_a_field_replaced_never_break(work, fmt, data):
    docs = base_documents(fmt)
    _, doc = docs[data.draw(st.integers(0, len(docs) - 1))]
    doc = dict(doc)
    key = data.draw(st.sampled_from((*KEYS, *doc)))
    doc[key] = data.draw(trees)
    check = check_file(fmt, _write(work, yaml.safe_dump(doc, allow_unicode=True)))
    _assert_clean(check, fmt)


@pytest.mark.parametrize("fmt", FORMATS)
@FUZZ
@given(text=st.text(max_size=300))
def test_any_text_never_breaks(work, fmt, text):
    _assert_clean(check_file(fmt, _write(work, text)), fmt)


@pytest.mark.parametrize("fmt", FORMATS)
def test_seeded_fuzzer_files_never_break_and_run_no_code(work, fmt):
    marker = work / MARKER
    fuzzer = FileFuzzer(fmt, seed=11, marker=marker)
    outcomes = {o: 0 for o in Outcome}
    for i in range(120):
        check = check_file(fmt, _write(work, fuzzer.generate(), f"{fmt}-{i}.yaml"))
        _assert_clean(check, fmt)
        outcomes[check.outcome] += 1
    assert not marker.exists()
    assert outcomes[Outcome.REFUSED] >= 100


@pytest.mark.parametrize("fmt", FORMATS)
def test_the_shipped_documents_load_as_the_fuzzer_writes_them(work, fmt):
    """The starting points are valid: what the mutations break, they break."""
    for name, doc in base_documents(fmt):
        check = check_file(fmt, _write(work, yaml.safe_dump(doc, allow_unicode=True, sort_keys=False), name))
        assert check.outcome is Outcome.LOADED, (name, check.error)


def test_the_fuzzer_is_seeded():
    a = FileFuzzer("design", seed=3, marker=Path("m"))
    b = FileFuzzer("design", seed=3, marker=Path("m"))
    c = FileFuzzer("design", seed=4, marker=Path("m"))
    first = [a.generate() for _ in range(20)]
    assert first == [b.generate() for _ in range(20)]
    assert first != [c.generate() for _ in range(20)]


@pytest.mark.parametrize("fmt", FORMATS)
def test_a_file_cannot_run_code(work, fmt):
    marker = work / "ran"
    text = f'version: 1\nname: !!python/object/apply:os.system ["touch {marker}"]\n'
    check = check_file(fmt, _write(work, text))
    assert check.outcome is Outcome.REFUSED and "(yaml)" in check.field
    assert not marker.exists()


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("? [a, b]\n: 1\nversion: 1\n", "(yaml)"),  # a list as a key
        ("version: 1\nname: " + "[" * 5000 + "]" * 5000 + "\n", "(yaml)"),  # nesting deeper than Python recurses
        (
            "version: 1\norigin: {x: " + "9" * 400 + ", y: 0.5}\nbricks: [{class: X1-Y1-Z2, at: [0, 0, 0]}]\n",
            "origin.x",
        ),
        (
            "version: 1\norigin: {x: 0.6, y: 0.5}\nbricks: [" + "{class: X1-Y1-Z2, at: [0, 0, 0]}, " * 600 + "]\n",
            "bricks",
        ),
    ],
)
def test_hostile_design_files_are_refused_by_field(work, text, field):
    check = check_file("design", _write(work, text))
    assert check.outcome is Outcome.REFUSED, check.error
    assert check.field == field


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("version: 1\nconstruction: " + "a" * 300 + "\n", "construction"),  # a name the system refuses
        ('version: 1\nconstruction: "designs/\\0castle.yaml"\n', "construction"),  # a null byte
        ("version: 1\nseed: !!timestamp 2001-13-45\n", "(yaml)"),  # PyYAML's own constructors fail
        ("version: 1\nseed: !!timestamp not-a-date\n", "(yaml)"),
    ],
)
def test_hostile_scenario_files_are_refused_by_field(work, text, field):
    check = check_file("scenario", _write(work, text))
    assert check.outcome is Outcome.REFUSED, check.error
    assert check.field == field


def test_a_billion_laughs_is_refused_quickly(work):
    laughs = ["a0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    laughs += [f"a{k}: &a{k} [{', '.join([f'*a{k - 1}'] * 9)}]" for k in range(1, 9)]
    text = "version: 1\n" + "\n".join(laughs) + "\nblocks: *a8\n"
    check = check_file("scenario", _write(work, text))
    assert check.outcome is Outcome.REFUSED and check.field
    assert len(check.error) < file_fuzzer.MAX_MESSAGE


def test_error_messages_stay_short_whatever_the_value():
    deep: object = 1
    for _ in range(3000):
        deep = [deep]
    for value in (10**5000, deep, "a" * 10**5, {"k": list(range(10**4))}, math.nan):
        msg = str(ScenarioError("f.yaml", "a\nb" * 100, value, "bad"))
        assert "\n" not in msg
        assert len(msg) < 2 * SHOWN_VALUE + 100, msg


def test_check_file_reports_a_loader_that_breaks(work, monkeypatch):
    """The checker itself must fail on what it looks for: a traceback, and a refusal that names nothing."""

    def raises(_path):
        raise TypeError("boom")

    monkeypatch.setattr(file_fuzzer, "loader", lambda fmt: raises)
    check = check_file("design", _write(work, "version: 1\n"))
    assert check.outcome is Outcome.BROKEN and "TypeError: boom" in check.error

    def refuses_anonymously(path):
        raise ScenarioError(str(path), "", None, "bad")

    monkeypatch.setattr(file_fuzzer, "loader", lambda fmt: refuses_anonymously)
    assert check_file("design", _write(work, "version: 1\n")).outcome is Outcome.BROKEN

    def refuses_at_length(path):
        raise ScenarioError(str(path), "x", None, "bad " * 500)

    monkeypatch.setattr(file_fuzzer, "loader", lambda fmt: refuses_at_length)
    assert check_file("design", _write(work, "version: 1\n")).outcome is Outcome.REFUSED  # the problem is cut


def test_a_construction_naming_a_file_that_is_not_a_design_names_both_and_shows_none_of_it(work):
    check = check_file("scenario", _write(work, "version: 1\nconstruction: /etc/passwd\n"))
    assert check.outcome is Outcome.REFUSED, check.error
    assert check.field.startswith("construction (/etc/passwd") and "root:" not in check.error
