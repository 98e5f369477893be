"""Configs refused before any job, in one line naming the key or file: a value of the wrong type at every key
of the schema (ikrl.validation.check_workflow_config, what the Snakefile runs first), and what reaches
Snakemake before the Snakefile (a --configfile that is a directory). The table of other refusals, each
through a real workflow run, is tests/test_workflow.py::test_invalid_config_fails_before_any_job."""

from __future__ import annotations

import copy
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml
from workflow_run import TABLE, copy_project, snakemake

from ikrl.validation import check_workflow_config, config_key

ROOT = Path(__file__).resolve().parents[1]
SCHEMA = ROOT / "workflow/schemas/config.schema.yaml"


def _smoke() -> dict:
    """config/smoke.yaml with the schema's defaults filled in: a value at every key the schema gives one."""
    config = yaml.safe_load((ROOT / "config/smoke.yaml").read_text())
    check_workflow_config(config, SCHEMA)
    return config


def _leaves(node, path=()) -> Iterator[tuple[tuple, object]]:
    yield path, node
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for key, value in items:
        yield from _leaves(value, (*path, key))


def _wrong_types(value) -> list:
    """Values of other JSON types than ``value``'s (a bool is no int here; None where null is not allowed)."""
    if isinstance(value, bool):
        return ["yes", 1]
    if isinstance(value, int):
        return ["3", 1.5, True, [1]]
    if isinstance(value, float):
        return ["0.5", [0.5], None]
    if isinstance(value, str):
        return [5, [value], None]
    if isinstance(value, list):
        return [3, "x", {"a": 1}]
    if isinstance(value, dict):
        return [7, "x", [1]]
    return ["x", [1]]  # a null: only where the schema allows another type as well


def _cases() -> list:
    config = _smoke()
    cases = []
    for path, value in _leaves(config):
        if not path or any(isinstance(part, int) and part > 0 for part in path):  # a list's first item stands for all
            continue
        for wrong in _wrong_types(value)[:2]:
            cases.append(pytest.param(path, wrong, id=f"{config_key(config, path)}={wrong!r}"))
    return cases


def _set(config: dict, path: tuple, value) -> dict:
    changed = copy.deepcopy(config)
    node = changed
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return changed


SMOKE = _smoke()


@pytest.mark.parametrize(("path", "wrong"), _cases())
def test_a_wrong_type_at_any_key_is_refused_in_one_line_naming_it(path, wrong):
    """Every key of the (default-filled) smoke config, each value replaced by one of another type: refused
    with one line naming its dotted key (a hyperparameter: its section and the field), never a traceback."""
    name = config_key(SMOKE, path)
    with pytest.raises(ValueError) as refused:
        check_workflow_config(_set(SMOKE, path, wrong), SCHEMA)
    message = str(refused.value)
    assert "\n" not in message
    if path[:2] in (("sac", "hyperparameters"), ("latent", "hyperparameters")) and len(path) > 2:
        # checked by the typed configs (SACConfig, LatentConfig): the section, then the field
        assert message.startswith(f"config key {'.'.join(map(str, path[:2]))}") and str(path[-1]) in message
    else:
        assert message.startswith(f"config key {name}: "), message


@pytest.mark.parametrize(
    ("patch", "named"),
    [
        ({"sac": {"by_n_joints": {2: {"gamma": "high"}}}}, "config key sac.hyperparameters (N = 2): SACConfig.gamma"),
        ({"sac": {"n_joints_by_variant": {"baseline": 2}}}, "config key sac.n_joints_by_variant.baseline: 2 is not"),
        ({"sac": {"learning_curve": {"every": 100, "grid_size": "5"}}}, "config key sac.learning_curve.grid_size: '5'"),
        ({"kernels": 5}, "config key kernels: 5 is not one of"),
        ({"latent": {"batching": ["stacked"]}}, "config key latent.batching: ['stacked'] is not one of"),
        ({"name": 7}, "config key name: 7 is not of type 'string'"),
        ({"datasets": {"sizes": {"train": "many"}}}, "config key datasets.sizes.train: 'many' is not of type"),
        # NaN passes the schema's bounds (every comparison with it is false); the job would refuse it, not the start
        ({"datasets": {"std": float("nan")}}, "config key datasets.std: nan is not a finite number"),
        ({"env": {"epsilon": float("inf")}}, "config key env.epsilon: inf is not a finite number"),
        ({"datasets": {"truncation": 1e-12}}, "config key datasets.truncation: truncation 1e-12 keeps only"),
    ],
    ids=lambda case: case if isinstance(case, str) else None,
)
def test_keys_the_smoke_config_leaves_out_are_checked_too(patch, named):
    config = copy.deepcopy(SMOKE)
    for section, values in patch.items():
        if isinstance(values, dict) and isinstance(config.get(section), dict):
            config[section] = {**config[section], **values}
        else:
            config[section] = values
    with pytest.raises(ValueError) as refused:
        check_workflow_config(config, SCHEMA)
    assert str(refused.value).startswith(named), refused.value


def test_list_items_are_named_by_their_index():
    config = {"latent": {"experiments": [{"kind": "vae"}, {"kind": "vae", "latent_dims": [2]}]}}
    assert config_key(config, ["latent", "experiments", 1, "latent_dims", 0]) == "latent.experiments[1].latent_dims[0]"
    assert config_key({"sac": {"by_n_joints": {10: {}}}}, ["sac", "by_n_joints", 10]) == "sac.by_n_joints.10"
    assert config_key(config, []) == "(top level)"


# The keywords of JSON schema (draft 2020-12) a schema node may hold; anything else in a node is a typo or YAML
# misread (an unquoted comma in a flow mapping's description splits it into stray keys, which jsonschema ignores).
SCHEMA_KEYWORDS = {
    *("$schema", "$id", "$ref", "$defs", "$comment", "title", "description", "default", "examples", "deprecated"),
    *("type", "enum", "const", "properties", "additionalProperties", "patternProperties", "propertyNames"),
    *("required", "minProperties", "maxProperties", "items", "prefixItems", "minItems", "maxItems", "uniqueItems"),
    *("contains", "minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum", "multipleOf"),
    *("minLength", "maxLength", "pattern", "format", "anyOf", "oneOf", "allOf", "not", "if", "then", "else"),
}


def _schema_nodes(node: dict, path: str = "(root)") -> Iterator[tuple[str, dict]]:
    """Every schema node under ``node`` (not its data: defaults and enums are values), with a dotted path."""
    yield path, node
    for name, sub in node.get("properties", {}).items():
        yield from _schema_nodes(sub, f"{path}.{name}")
    for name, sub in node.get("patternProperties", {}).items():
        yield from _schema_nodes(sub, f"{path}[{name}]")
    for keyword in ("items", "additionalProperties", "not", "if", "then", "else", "contains", "propertyNames"):
        if isinstance(node.get(keyword), dict):
            yield from _schema_nodes(node[keyword], f"{path}.{keyword}")
    for keyword in ("anyOf", "oneOf", "allOf", "prefixItems"):
        for index, sub in enumerate(node.get(keyword, [])):
            yield from _schema_nodes(sub, f"{path}.{keyword}[{index}]")


def test_every_schema_node_holds_only_json_schema_keywords_and_one_description_string():
    nodes = list(_schema_nodes(yaml.safe_load(SCHEMA.read_text())))
    assert len(nodes) > 50  # the walk reaches the nested sections
    for path, node in nodes:
        assert set(node) <= SCHEMA_KEYWORDS, f"{path}: not JSON-schema keywords: {sorted(set(node) - SCHEMA_KEYWORDS)}"
        if "description" in node:
            description = node["description"]
            assert isinstance(description, str) and description.strip(), f"{path}: description {description!r}"
            # a description cut at a comma leaves an unclosed parenthesis
            assert description.count("(") == description.count(")"), f"{path}: description {description!r}"


# ------------------------------------------------------------------------------ through Snakemake


@pytest.mark.slow
def test_the_snakefile_names_a_list_items_key_in_one_line(tmp_path):
    project = copy_project(tmp_path / "project")
    config = yaml.safe_load((project / "config/smoke.yaml").read_text())
    config["latent"]["experiments"][1]["kind"] = "vea"
    (project / "config/bad.yaml").write_text(yaml.safe_dump(config))
    result = snakemake(project, "-n", TABLE, "--configfile", "config/bad.yaml")
    assert result.returncode == 2, result.stderr[-3000:]
    assert result.stderr.strip().splitlines()[-1] == (
        "config error: config key latent.experiments[1].kind: 'vea' is not one of ['vae', 'supervised']"
    )
    assert "Traceback" not in result.stderr and not (project / "results").exists()


@pytest.mark.slow
def test_a_configfile_that_is_a_directory_fails_before_any_job(tmp_path):
    """Snakemake loads every --configfile on its command line before it reads the Snakefile, so no check of
    the workflow's runs first: it fails before any job, naming the path in the last line of its traceback
    (IsADirectoryError, on stdout; an expected failure while it does). `ikrl check-config`, which
    `make report` runs before Snakemake, says it in one line."""
    project = copy_project(tmp_path / "project")
    (project / "config/overlay").mkdir()
    checked = subprocess.run([sys.executable, "-m", "ikrl", "check-config", "config/overlay"], cwd=project,
                             capture_output=True, text=True)  # fmt: skip
    assert checked.returncode == 2
    assert checked.stderr == "ikrl check-config: error: config file config/overlay: Is a directory\n"
    result = snakemake(project, "-n", TABLE, "--configfile", "config/overlay")
    assert result.returncode != 0
    named = [line for line in f"{result.stdout}\n{result.stderr}".splitlines() if "config/overlay" in line]
    assert any("Is a directory" in line for line in named), result.stdout[-2000:] + result.stderr[-2000:]
    assert not (project / "results").exists() and not (project / "mlflow.db").exists()
    if "IsADirectoryError" in result.stdout + result.stderr:  # Snakemake's traceback (on stdout)
        pytest.xfail(f"Snakemake reads --configfile before the Snakefile can check it: {named[-1]}")
    assert result.stderr.strip().splitlines()[-1].startswith("config error: config file config/overlay")
