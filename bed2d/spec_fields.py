"""The machinery of the specs' fields: each field's unit, rule and meaning in its metadata, checked when
a spec is made (re-exported by :mod:`bed2d.spec`)."""

from __future__ import annotations

import difflib
import math
from dataclasses import field, fields

import tomli_w

AUTO = "auto"


class ConfigError(ValueError):
    """A configuration value breaks its rule. str() is one line."""

    __module__ = "bed2d.spec"  # where users import it from (tracebacks, pickles)


def _rule(unit: str, rule: str, check, doc: str, kind: type = float):
    return {"unit": unit, "rule": rule, "check": check, "doc": doc, "kind": kind}


def _positive(unit, doc, kind=float):
    return _rule(unit, "must be > 0", lambda x: x > 0, doc, kind)


def _non_negative(unit, doc, kind=float):
    return _rule(unit, "must be >= 0", lambda x: x >= 0, doc, kind)


def _fraction(doc, lo_open=False):
    if lo_open:
        return _rule("1", "must be in (0, 1)", lambda x: 0 < x < 1, doc)
    return _rule("1", "must be in [0, 1)", lambda x: 0 <= x < 1, doc)


def _spec_field(default, meta):
    return field(default=default, metadata=meta)


class _Spec:
    """Shared validation: type and rule of every field, from its metadata."""

    SECTION = ""

    def __post_init__(self):
        for f in fields(self):
            meta = f.metadata
            value = getattr(self, f.name)
            name = f"{self.SECTION}.{f.name}"
            kind = meta.get("kind", float)
            literal = AUTO if meta.get("auto") is True else meta.get("auto")
            if literal and value == literal:
                continue
            if kind is str:
                if not isinstance(value, str) or not meta["check"](value):
                    raise ConfigError(f"{name} = {value!r}: {meta['rule']}")
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"{name} = {value!r}: must be {literal!r} or a number" if literal
                                  else f"{name} = {value!r}: must be a number")
            if kind is int:
                if not (math.isfinite(value) and float(value).is_integer()):
                    raise ConfigError(f"{name} = {value!r}: must be a whole number")
                value = int(value)
            else:
                if not math.isfinite(value):
                    raise ConfigError(f"{name} = {value!r}: must be finite")
                value = float(value)
            object.__setattr__(self, f.name, value)
            if not meta["check"](value):
                raise ConfigError(f"{name} = {value!r}: {meta['rule']}")


def did_you_mean(word: str, options) -> str:
    close = difflib.get_close_matches(word, list(options), n=1)
    return f" (did you mean '{close[0]}'?)" if close else f" (known: {', '.join(options)})"


def commented_toml(config, comments: bool = True) -> str:
    """A configuration (a dataclass of spec sections) as TOML; with comments, each field's unit and meaning."""
    text = tomli_w.dumps(config.to_dict())
    if not comments:
        return text
    docs = {}
    for section in fields(config):
        for f in fields(section.default_factory):
            unit = f.metadata.get("unit", "")
            unit = f" [{unit}]" if unit and unit not in ("", "1") else ""
            docs[(section.name, f.name)] = f"{f.metadata.get('doc', '')}{unit}"
    out, section = [], None
    for line in text.splitlines():
        if line.startswith("["):
            section = line.strip("[]")
        elif "=" in line and section:
            key = line.split("=", 1)[0].strip()
            doc = docs.get((section, key))
            if doc:
                line = f"{line:<32} # {doc}"
        out.append(line)
    return "\n".join(out) + "\n"
