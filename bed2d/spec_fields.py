"""The machinery of the specs' fields: each field's unit, rule and meaning in its metadata, checked when
a spec is made (re-exported by :mod:`bed2d.spec`)."""

from __future__ import annotations

import math
from dataclasses import field, fields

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
