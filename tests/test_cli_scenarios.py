"""``ttpjax scenarios show`` and ``ttpjax init``: printing and copying scenarios.

The printed or copied TOML must read back (with :mod:`tomllib`, independently of the
package's writer) to the same scenario: the file as written, or with ``--set``/``--full``
the validated config with every default filled in.
"""

from __future__ import annotations

import json

import pytest
import tomllib

from ttpjax import scenarios as S
from ttpjax.cli import main

NAMES = sorted(S.available())


def _run(capsys, *argv):
    code = main(list(argv))
    cap = capsys.readouterr()
    assert code == 0, cap.err
    return cap.out


@pytest.mark.parametrize("name", NAMES)
def test_show_prints_the_file_as_written(name, capsys):
    out = _run(capsys, "scenarios", "show", name)
    path = S.SCENARIO_DIR / f"{name}.toml"
    assert out == path.read_text().rstrip("\n") + "\n"  # comments (assumptions) included
    assert tomllib.loads(out) == tomllib.loads(path.read_text())


def test_show_full_is_the_validated_config(capsys):
    out = _run(capsys, "scenarios", "show", "exp25-mwir", "--full")
    assert tomllib.loads(out) == S.load_config("exp25-mwir")
    out = _run(capsys, "scenarios", "show", "exp25-mwir", "--set", "imager.f_number=3")
    assert tomllib.loads(out) == S.load_config("exp25-mwir", ["imager.f_number=3"])


def test_show_json_holds_the_text(capsys):
    obj = json.loads(_run(capsys, "scenarios", "show", "report-4.5", "--json"))
    assert obj["scenario"] == "report-4.5"
    assert tomllib.loads(obj["toml"]) == S.read("report-4.5")


def test_list_is_the_default_action(capsys):
    assert _run(capsys, "scenarios") == _run(capsys, "scenarios", "list")
    assert json.loads(_run(capsys, "scenarios", "--json")) == S.available()


@pytest.mark.parametrize("name", NAMES)
def test_init_copies_every_value_and_the_comments(name, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    _run(capsys, "init", "my-camera", "--from", name)
    text = (tmp_path / "my-camera.toml").read_text()
    source = (S.SCENARIO_DIR / f"{name}.toml").read_text()
    comments = [ln for ln in source.splitlines() if ln.lstrip().startswith("#")]
    assert [ln for ln in text.splitlines() if ln.lstrip().startswith("#")] == comments
    copy, original = tomllib.loads(text), tomllib.loads(source)
    assert copy.pop("name") == "my-camera"
    original.pop("name", None)
    assert copy == original
    cfg = S.load_config(str(tmp_path / "my-camera.toml"))
    assert {**cfg, "name": name} == S.load_config(name)


def test_init_with_set_writes_the_changed_config(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    _run(capsys, "init", "fast.toml", "--from", "exp25-mwir", "--set", "imager.f_number=1.5")
    cfg = S.load_config(str(tmp_path / "fast.toml"))
    assert cfg["imager"]["f_number"] == 1.5 and cfg["name"] == "fast"
    expected = S.load_config("exp25-mwir", ["imager.f_number=1.5"])
    assert {**cfg, "name": expected["name"]} == expected


def test_init_replaces_a_file_only_with_force(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    target = tmp_path / "cam.toml"
    target.write_text("# mine\n")
    assert main(["init", "cam", "--from", "report-4.5"]) == 2
    assert "exists" in capsys.readouterr().err
    assert target.read_text() == "# mine\n"
    _run(capsys, "init", "cam", "--from", "report-4.5", "--force")
    assert tomllib.loads(target.read_text())["name"] == "cam"


def test_renamed_text_adds_a_missing_name():
    text = 'description = "d"\n\n[imager]\ntype = "generic"\n'
    out = S.renamed_text(text, "x")
    assert tomllib.loads(out) == {"description": "d", "name": "x",
                                  "imager": {"type": "generic"}}
    assert tomllib.loads(S.renamed_text('[imager]\ntype = "generic"\n', "y"))["name"] == "y"


def test_docs_print_every_embedded_scenario():
    page = (S.SCENARIO_DIR.parents[1] / "docs" / "scenarios.md").read_text()
    for name in NAMES:
        text = (S.SCENARIO_DIR / f"{name}.toml").read_text().rstrip("\n")
        assert f"### `{name}`\n\n```toml\n{text}\n```" in page, name
