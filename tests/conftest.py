"""Shared test set-up: the repository root, and the headless platform for the renderer tests."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")


@pytest.fixture
def root() -> Path:
    """The repository root (the scene specs are under ``root / "scenes"``)."""
    return ROOT


# ------------------------------------------------------------------- the output schema (study/schemas/output.schema.json)
def schema_errors(value, schema: dict, root: dict, where: str = "$") -> list[str]:
    """Where ``value`` breaks ``schema``: the subset of JSON Schema that study/schemas/output.schema.json uses
    ($ref to #/$defs, type, enum, properties, required, additionalProperties, items, minItems, maxItems, minimum)."""
    if "$ref" in schema:
        ref = schema["$ref"]
        assert ref.startswith("#/$defs/"), ref
        target = root["$defs"][ref.split("/", 2)[2]]
        extra = {k: v for k, v in schema.items() if k not in ("$ref", "description")}
        return schema_errors(value, target, root, where) + (schema_errors(value, extra, root, where) if extra else [])
    errs: list[str] = []
    types = schema.get("type")
    if types is not None:
        names = [types] if isinstance(types, str) else types
        check = {"object": lambda v: isinstance(v, dict), "array": lambda v: isinstance(v, list),
                 "string": lambda v: isinstance(v, str), "boolean": lambda v: isinstance(v, bool),
                 "null": lambda v: v is None,
                 "integer": lambda v: isinstance(v, int) and not isinstance(v, bool),
                 "number": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool)}
        if not any(check[t](value) for t in names):
            return [f"{where}: expected {'/'.join(names)}, got {type(value).__name__} {str(value)[:60]}"]
    if "enum" in schema and value not in schema["enum"]:
        errs.append(f"{where}: {value!r} not in {schema['enum']}")
    if "minimum" in schema and isinstance(value, (int, float)) and not isinstance(value, bool) and value < schema["minimum"]:
        errs.append(f"{where}: {value} < {schema['minimum']}")
    if isinstance(value, dict):
        props = schema.get("properties", {})
        errs += [f"{where}: missing {k!r}" for k in schema.get("required", []) if k not in value]
        if schema.get("additionalProperties", True) is False:
            errs += [f"{where}: {k!r} is not in the schema" for k in value if k not in props]
        for k, v in value.items():
            if k in props:
                errs += schema_errors(v, props[k], root, f"{where}.{k}")
    if isinstance(value, list):
        if "minItems" in schema and len(value) < schema["minItems"]:
            errs.append(f"{where}: {len(value)} items < {schema['minItems']}")
        if "maxItems" in schema and len(value) > schema["maxItems"]:
            errs.append(f"{where}: {len(value)} items > {schema['maxItems']}")
        if "items" in schema:
            for i, v in enumerate(value):
                errs += schema_errors(v, schema["items"], root, f"{where}[{i}]")
    return errs


@pytest.fixture(scope="session")
def output_schema() -> dict:
    """The one output schema, as the installed package ships it."""
    import json
    from importlib.resources import files

    return json.loads(files("study").joinpath("schemas", "output.schema.json").read_text(encoding="utf-8"))


@pytest.fixture(scope="session")
def check_output(output_schema):
    """``check_output(command, stdout_text)``: the parsed object, asserted to be one JSON object on one line (the
    compact default) that validates against the command's schema."""
    import json

    def check(command: str, text: str, compact: bool = True) -> dict:
        if compact:
            assert text.count("\n") == 1 and text.endswith("\n"), f"{command}: expected one line of JSON"
        obj = json.loads(text)
        errs = schema_errors(obj, {"$ref": f"#/$defs/{command}"}, output_schema)
        assert not errs, f"{command}: " + "; ".join(errs[:5])
        return obj

    return check
