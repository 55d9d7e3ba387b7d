"""The JSON schema (draft 2020-12) of config/config.yaml, generated from the typed stage configs.

The dataclasses stay the one source of truth: types, Literal choices, bounds (annotated-types),
defaults, and each field's inline `# comment` as its description. Profiles and subject
overrides hold partial stage sections: the same keys and bounds, no defaults (a key left out
there is inherited, not reset). `python -m pfavatar.config_schema` rewrites
workflow/schemas/config.schema.json; a test checks the committed file is current.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import io
import json
import textwrap
import tokenize
import types
import typing
from functools import cache
from typing import Annotated, Any, Literal, TypeVar, get_args, get_origin

import annotated_types as at

from pfavatar.config import bounds, field_types, is_config_class, to_dict
from pfavatar.io.atomic import write_text
from pfavatar.names import SAFE_NAME
from pfavatar.sections import SECTIONS, section_class
from pfavatar.workflow_config import VARIANT_SECTIONS, BenchConfig, PathsConfig, SubjectConfig

SCHEMA_PATH = "workflow/schemas/config.schema.json"
REGENERATE = f"python -m pfavatar.config_schema  (writes {SCHEMA_PATH})"
_KEYWORDS = {at.Ge: ("minimum", "ge"), at.Gt: ("exclusiveMinimum", "gt"),
             at.Le: ("maximum", "le"), at.Lt: ("exclusiveMaximum", "lt")}


@cache
def field_comments(cls: type) -> dict[str, str]:
    """Field name -> the `# comment` after its declaration (on its last line, for multi-line defaults)."""
    source = textwrap.dedent(inspect.getsource(cls))
    comments = {tok.start[0]: tok.string.lstrip("#").strip()
                for tok in tokenize.generate_tokens(io.StringIO(source).readline) if tok.type == tokenize.COMMENT}
    body = ast.parse(source).body[0].body
    return {node.target.id: comments[node.end_lineno] for node in body
            if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and node.end_lineno in comments}


class Builder:
    """Type -> schema; each dataclass becomes one entry of `$defs` (full or partial)."""

    def __init__(self):
        self.defs: dict[str, dict] = {}

    def ref(self, tp: Any, partial: bool) -> dict:
        cls = get_origin(tp) or tp
        args = "".join(_arg_name(a) for a in get_args(tp))
        name = f"{cls.__name__}{args}{'Partial' if partial else ''}"
        if name not in self.defs:
            self.defs[name] = {}  # reserved first: a def may refer to itself
            self.defs[name] = self.object(tp, partial)
        return {"$ref": f"#/$defs/{name}"}

    def object(self, tp: Any, partial: bool) -> dict:
        cls, hints = field_types(tp)
        comments = field_comments(cls)
        props, required = {}, []
        for f in dataclasses.fields(cls):
            prop = self.type(hints[f.name], partial)
            if f.name in comments:
                prop = {"description": comments[f.name], **prop}
            if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING:
                if not partial:
                    default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
                    prop["default"] = to_dict(default)
            elif not partial:
                required.append(f.name)
            props[f.name] = prop
        out = {"type": "object", "additionalProperties": False, "properties": props}
        if cls.__doc__ and not cls.__doc__.startswith(f"{cls.__name__}("):  # not the dataclass's generated one
            out = {"description": inspect.cleandoc(cls.__doc__).split("\n\n")[0], **out}
        if required:
            out["required"] = required
        return out

    def type(self, tp: Any, partial: bool) -> dict:
        origin, args = get_origin(tp), get_args(tp)
        if tp is Any:
            return {}
        if isinstance(tp, TypeVar):
            return self.type(tp.__bound__ or Any, partial)
        if origin is Annotated:
            out = dict(self.type(args[0], partial))
            for bound in bounds(args[1:]):
                keyword, attr = _KEYWORDS[type(bound)]
                out[keyword] = getattr(bound, attr)
            return out
        if origin is typing.Union or origin is types.UnionType:
            return {"anyOf": [self.type(a, partial) for a in args]}
        if origin is Literal:
            return {"enum": list(args)}
        if is_config_class(tp):
            return self.ref(tp, partial)
        if origin in (tuple, list):
            if origin is tuple and args and args[-1] is not Ellipsis:
                items = [self.type(a, partial) for a in args]
                return {"type": "array", "prefixItems": items, "items": False, "minItems": len(items)}
            return {"type": "array", "items": self.type(args[0], partial) if args else {}}
        if origin is dict:
            return {"type": "object", "additionalProperties": self.type(args[1], partial) if args else {}}
        simple = {bool: "boolean", int: "integer", float: "number", str: "string", type(None): "null"}
        if tp in simple:
            return {"type": simple[tp]}
        raise TypeError(f"no JSON schema for config type {tp!r}")


def _arg_name(tp: Any) -> str:
    """A def-name part for a generic dataclass's argument, e.g. Annotated[float, Gt(0)] -> NumberGt0."""
    if get_origin(tp) is Annotated:
        base, *meta = get_args(tp)
        parts = [f"{type(b).__name__}{getattr(b, _KEYWORDS[type(b)][1])}" for b in bounds(tuple(meta))]
        return _arg_name(base) + "".join(parts).replace("-", "m").replace(".", "p")
    return {float: "Number", int: "Integer"}.get(tp, getattr(tp, "__name__", "Any"))


def config_schema() -> dict:
    """The schema of the whole config file: stage sections, subjects, profiles, variants, paths, bench."""
    b = Builder()
    sections = {stage: b.ref(section_class(stage), partial=False) for stage in SECTIONS}
    overrides = {"type": "object", "additionalProperties": False,
                 "properties": {stage: b.ref(section_class(stage), partial=True) for stage in SECTIONS}}
    b.defs["StageOverrides"] = {"description": "Partial stage sections: each key overrides the stage defaults", **overrides}
    subject = b.object(SubjectConfig, partial=False)
    subject["properties"]["overrides"] = {"description": "per-stage overrides of this subject",
                                          "$ref": "#/$defs/StageOverrides"}
    names = {"pattern": SAFE_NAME.pattern}
    variant_overrides = {stage: b.ref(section_class(stage), partial=True) for stage in VARIANT_SECTIONS}
    variant = {"type": "object", "additionalProperties": False, "properties": {
        **variant_overrides,
        "profiles": {"description": "profile name -> more of this variant's overrides for subjects of that profile",
                     "type": "object", "additionalProperties": {"type": "object", "additionalProperties": False,
                                                                "properties": variant_overrides}},
    }}
    bench = b.object(BenchConfig, partial=False)
    bench["properties"]["sets"]["propertyNames"] = names
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "pfavatar workflow config",
        "description": f"Generated from the typed stage configs by {REGENERATE}; do not edit.",
        "type": "object",
        "additionalProperties": False,
        "properties": {
            **sections,
            "subjects": {"description": "subject name -> its album, class word, attributes, profile and overrides",
                         "type": "object", "propertyNames": names, "additionalProperties": subject},
            "profiles": {"description": "profile name -> partial stage sections a subject may select",
                         "type": "object", "additionalProperties": {"$ref": "#/$defs/StageOverrides"}},
            "variants": {"description": "variant name -> partial sections of the stages a variant may change (ablations)",
                         "type": ["object", "null"], "propertyNames": names, "additionalProperties": {"anyOf": [variant, {"type": "null"}]}},
            "paths": b.object(PathsConfig, partial=False),
            "bench": bench,
        },
        "$defs": dict(sorted(b.defs.items())),
    }


def schema_text() -> str:
    return json.dumps(config_schema(), indent=2) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default=SCHEMA_PATH, help=f"where to write it (default: {SCHEMA_PATH})")
    write_text(parser.parse_args(argv).out, schema_text())


if __name__ == "__main__":
    main()
