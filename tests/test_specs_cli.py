"""The specs on the command line (issue 11): the shipped experiments as package data (`smctl
experiments`, `smctl init`), the spec's JSON Schema (`smctl schema`, the editors' first line, the
generated reference) and "did you mean" for an unknown key."""

from __future__ import annotations

import json
import pathlib
import re

import pytest
import yaml
from typer.testing import CliRunner

from smctl.cli import app

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXP = ROOT / "experiments"
SHIPPED = sorted(EXP.glob("*.yaml"))
REGENERATE = "python -m smctl.spec.schema"
runner = CliRunner()


def _is_sweep(data) -> bool:
    return "base" in data and "duration" not in data


class Yaml12Loader(yaml.SafeLoader):
    """YAML as an editor reads it (YAML 1.2 core schema): ``1.0e5`` is a float, as it is for smctl
    (PyYAML's YAML 1.1 reads it as text, which pydantic then converts)."""


Yaml12Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?$|^[-+]?\.(inf|Inf|INF)$|^\.(nan|NaN|NAN)$"),
    list("-+0123456789."))


# --------------------------------------------------------------------------- smctl experiments


def test_experiments_lists_every_shipped_spec_with_its_description():
    r = runner.invoke(app, ["experiments"])
    assert r.exit_code == 0, r.output
    assert len(SHIPPED) == 13
    for p in SHIPPED:
        data = yaml.safe_load(p.read_text())
        line = next((l for l in r.output.splitlines() if re.search(rf"\b{p.stem}\b", l)), None)
        assert line is not None, (p.stem, r.output)
        assert ("sweep" if _is_sweep(data) else "experiment") in line, line
        assert data["description"] in r.output.replace("\n", " "), (p.stem, r.output)


# --------------------------------------------------------------------------- smctl init


def test_init_writes_a_copy_that_validates_and_never_overwrites(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, ["init", "mine"])
    assert r.exit_code == 0, r.output
    copy = tmp_path / "mine.yaml"
    shipped = (EXP / "fig1c_eq42.yaml").read_text().splitlines(keepends=True)
    got = copy.read_text().splitlines(keepends=True)
    assert got[1:] == shipped[1:]  # the spec as shipped, its schema line aside
    m = re.fullmatch(r"# yaml-language-server: \$schema=(\S+)\n", got[0])
    assert m, got[0]
    schema = pathlib.Path(m.group(1))
    assert schema.is_absolute() and json.loads(schema.read_text()) == json.loads((EXP / "spec.schema.json").read_text())
    v = runner.invoke(app, ["validate", "mine.yaml"])
    assert v.exit_code == 0 and "mine: valid" in v.output, v.output
    assert "smctl run mine.yaml" in r.output

    before = copy.read_bytes()
    again = runner.invoke(app, ["init", "mine", "--from", "fig1b_sign_1ms"])
    assert again.exit_code == 2, again.output
    assert again.output.startswith("error: mine.yaml: expected "), again.output
    assert "Traceback" not in again.output
    assert copy.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.yaml"]


def test_init_from_any_shipped_spec(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, ["init", "arm.yaml", "--from", "fig3_step"])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "arm.yaml").read_text().splitlines()[1:] == (EXP / "fig3_step.yaml").read_text().splitlines()[1:]


def test_init_of_a_sweep_brings_its_base_along_and_leaves_an_existing_one(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, ["init", "mysweep", "--from", "fig2a_sweep"])
    assert r.exit_code == 0, r.output
    sweep = (tmp_path / "mysweep.yaml").read_text().splitlines(keepends=True)
    assert sweep[1:] == (EXP / "fig2a_sweep.yaml").read_text().splitlines(keepends=True)[1:]
    m = re.fullmatch(r"# yaml-language-server: \$schema=(\S+)\n", sweep[0])
    assert m and json.loads(pathlib.Path(m.group(1)).read_text()) == json.loads((EXP / "sweep.schema.json").read_text())
    base = tmp_path / "fig1c_eq17.yaml"  # the sweep's base: fig1c_eq17.yaml, beside it
    assert base.read_text().splitlines()[1:] == (EXP / "fig1c_eq17.yaml").read_text().splitlines()[1:]
    v = runner.invoke(app, ["validate", "mysweep.yaml"])
    assert v.exit_code == 0, v.output

    base.write_text("# my own base\n" + base.read_text())
    mine = base.read_bytes()
    r = runner.invoke(app, ["init", "other", "--from", "fig2a_sweep"])
    assert r.exit_code == 0, r.output
    assert base.read_bytes() == mine and "fig1c_eq17.yaml" in r.output  # said, and left as it was


@pytest.mark.parametrize("args,field,hint", [
    (["init", "x", "--from", "fig1c_eq24"], "--from", "did you mean 'fig1c_eq42'"),
    (["init", "x", "--from", "nosuch"], "--from", "fig1c_eq42"),  # the names it knows
    (["init", "no/such/dir/x"], None, "no/such/dir"),
])
def test_init_bad_input_exits_2_and_writes_nothing(tmp_path, monkeypatch, args, field, hint):
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, args)
    assert r.exit_code == 2, r.output
    assert r.output.startswith("error: ") and hint in r.output, r.output
    if field:
        assert r.output.startswith(f"error: {field}: expected "), r.output
    assert "Traceback" not in r.output
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- smctl schema


def _schema_for(p):
    return "sweep.schema.json" if _is_sweep(yaml.safe_load(p.read_text())) else "spec.schema.json"


@pytest.mark.parametrize("args,name", [([], "spec.schema.json"), (["--sweep"], "sweep.schema.json")])
def test_schema_prints_the_schema_file(args, name):
    r = runner.invoke(app, ["schema", *args])
    assert r.exit_code == 0, r.output
    assert r.stdout == (EXP / name).read_text()
    doc = json.loads(r.stdout)
    assert doc["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert doc["type"] == "object" and doc["additionalProperties"] is False


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_every_shipped_spec_names_its_schema_on_its_first_line(path):
    first = path.read_text().splitlines()[0]
    m = re.fullmatch(r"# yaml-language-server: \$schema=(\S+)", first)
    assert m, first
    assert (path.parent / m.group(1)).resolve() == (EXP / _schema_for(path)).resolve()


def _keys_in_schema(value, node, defs, where):
    """Every key of ``value`` is a property the schema offers at that place (what an editor completes)."""
    if "$ref" in node:
        node = defs[node["$ref"].rsplit("/", 1)[1]]
    alts = node.get("anyOf") or node.get("oneOf")
    if alts:
        if isinstance(value, dict) and node.get("discriminator"):
            alts = [{"$ref": node["discriminator"]["mapping"][value.get("kind", "second_order")]}]
        for alt in alts:
            try:
                return _keys_in_schema(value, alt, defs, where)
            except AssertionError:
                continue
        raise AssertionError(f"{where}: no alternative of the schema takes {value!r}")
    if isinstance(value, dict):
        assert node.get("type") == "object", (where, node)
        props = node.get("properties")
        if props is None:  # a mapping of free keys (sweep overrides, parameters)
            return
        for k, v in value.items():
            assert k in props, f"{where}.{k}: not offered by the schema"
            _keys_in_schema(v, props[k], defs, f"{where}.{k}")
    elif isinstance(value, list) and "items" in node and isinstance(node["items"], dict):
        for i, v in enumerate(value):
            _keys_in_schema(v, node["items"], defs, f"{where}.{i}")


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_every_key_of_the_shipped_specs_is_in_their_schema(path):
    doc = json.loads((EXP / _schema_for(path)).read_text())
    _keys_in_schema(yaml.load(path.read_text(), Yaml12Loader), doc, doc.get("$defs", {}), "(top level)")


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_the_shipped_specs_are_valid_for_their_schema_as_an_editor_checks_them(path):
    jsonschema = pytest.importorskip("jsonschema")
    doc = json.loads((EXP / _schema_for(path)).read_text())
    errors = list(jsonschema.Draft202012Validator(doc).iter_errors(yaml.load(path.read_text(), Yaml12Loader)))
    assert not errors, [(list(e.path), e.message) for e in errors]


def test_the_schema_rejects_what_smctl_rejects():
    jsonschema = pytest.importorskip("jsonschema")
    doc = json.loads((EXP / "spec.schema.json").read_text())
    good = yaml.load((EXP / "fig1c_eq42.yaml").read_text(), Yaml12Loader)
    check = jsonschema.Draft202012Validator(doc)
    assert check.is_valid(good)
    for change in ({"colour": "blue"}, {"controller": {**good["controller"], "T": 0}},
                   {"controller": {**good["controller"], "law": "eq43"}}, {"duration": None}):
        assert not check.is_valid({**good, **change}), change


def _generated():
    from smctl.spec import schema

    return schema.generated_files()


@pytest.mark.parametrize("rel", ["experiments/spec.schema.json", "experiments/sweep.schema.json",
                                 "docs/spec-reference.md"])
def test_the_generated_files_are_current(rel):
    files = _generated()
    assert rel in files
    assert (ROOT / rel).read_text() == files[rel], f"{rel} is out of date: run `{REGENERATE}` to write it again"


def test_the_reference_names_every_field_with_its_description():
    """Every model has its section (its name in the heading), with a row per field and its description."""
    import typing

    from pydantic import BaseModel

    from smctl.spec.experiment import Spec
    from smctl.spec.sweep import SweepFile

    text = (ROOT / "docs" / "spec-reference.md").read_text()
    assert REGENERATE in text
    sections = {}
    for block in text.split("\n### ")[1:]:
        heading, _, body = block.partition("\n")
        m = re.search(r"\((\w+)\)$", heading)
        assert m, heading
        sections[m.group(1)] = body.replace("\\|", "|")

    def models_in(ann):
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            return [ann]
        return [m for a in typing.get_args(ann) for m in models_in(a)]

    seen = set()

    def walk(model):
        if model in seen:
            return
        seen.add(model)
        assert model.__name__ in sections, model.__name__
        body = sections[model.__name__]
        for name, f in model.model_fields.items():
            row = next((l for l in body.splitlines() if l.startswith(f"| `{name}` |")), None)
            assert row is not None, (model.__name__, name)
            assert (f.description or "") in row, (model.__name__, name, row)
            for sub in models_in(f.annotation):
                walk(sub)

    walk(Spec)
    walk(SweepFile)
    assert len(seen) == len(sections) >= 25


# --------------------------------------------------------------------------- did you mean


def _fig1c(**changes):
    data = yaml.safe_load((EXP / "fig1c_eq42.yaml").read_text())
    for path, value in changes.items():
        node = data
        *parents, last = path.split(".")
        for k in parents:
            node = node[int(k)] if isinstance(node, list) else node[k]
        node[last] = value
    return data


def _renamed(path, old, new):
    # (through JSON: a YAML alias, as fig3_step's axes share their controller, becomes a copy per use)
    data = json.loads(json.dumps(yaml.safe_load((EXP / path).read_text())))
    node = data
    *parents, last = old.split(".")
    for k in parents:
        node = node[int(k)] if isinstance(node, list) else node[k]
    node[new] = node.pop(last)
    return data


TYPOS = {  # the key meant, misspelt: the message names the key meant
    "top level": ("fig1c_eq42.yaml", "duration", "duratoin", "duratoin", "duration"),
    "nested": ("fig1c_eq42.yaml", "plant.gain", "gian", "plant.gian", "gain"),
    "two deep": ("fig1c_eq42.yaml", "plant.load.omega", "omgea", "plant.load.omgea", "omega"),
    "case": ("fig1c_eq42.yaml", "controller.T", "t", "controller.t", "T"),
    "arm (tagged union)": ("fig3_step.yaml", "plant.rotor_inertia", "rotor_inertias", "plant.rotor_inertias",
                           "rotor_inertia"),
    "list item": ("fig3_step.yaml", "axes.1.controller.law", "lwa", "axes.1.controller.lwa", "law"),
    "work space": ("fig4_compliance.yaml", "workspace.force_settle", "force_setle", "workspace.force_setle",
                   "force_settle"),
    "sweep file": ("fig2a_sweep.yaml", "overrides", "overides", "overides", "overrides"),
}


@pytest.mark.parametrize("case", sorted(TYPOS))
def test_an_unknown_key_gets_did_you_mean(case, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    source, old, new, field, meant = TYPOS[case]
    data = _renamed(source, old, new)
    if "base" in data:
        data["base"] = str(EXP / data["base"])
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(data, sort_keys=False))
    r = runner.invoke(app, ["validate", "bad.yaml"])
    assert r.exit_code == 2, r.output
    assert r.output.startswith(f"error: bad.yaml: {field}: unknown key"), r.output
    assert f"did you mean '{meant}'?" in r.output, r.output
    assert "more problem" not in r.output, r.output  # (the key it misspells is not missing as well)
    assert "Traceback" not in r.output


def test_an_unknown_key_far_from_any_field_lists_the_keys_there(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(_fig1c(**{"can.xyzzy": 1})))
    r = runner.invoke(app, ["validate", "bad.yaml"])
    assert r.exit_code == 2, r.output
    assert r.output.startswith("error: bad.yaml: can.xyzzy: unknown key"), r.output
    assert "did you mean" not in r.output
    from smctl.spec.experiment import CanSpec

    for name in CanSpec.model_fields:
        assert name in r.output, name
