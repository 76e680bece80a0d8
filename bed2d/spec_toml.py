"""Configurations from TOML files and ``section.field=value`` overrides, and written back as commented TOML
(the commented writer is :meth:`bed2d.spec.Config.to_toml`).

>>> with_overrides(Config(), ["drop.height=0.2"]).drop.height
0.2
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from .spec import Config, ConfigError
from .spec_fields import did_you_mean


def read_toml(path: str | Path) -> dict[str, Any]:
    """The tables of a TOML file; unreadable or malformed files are a one-line ConfigError."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror or exc})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: malformed TOML ({exc})") from None


def load_config(path: str | Path | None = None, overrides: list[str] | None = None) -> Config:
    """Read a TOML file (missing sections and fields take defaults), then apply overrides.

    A ``[sweep]`` table is left alone here: it is what ``bed2d sweep`` varies
    (:func:`bed2d.execution.sweep.load_sweep`).
    """
    cfg = Config()
    if path is not None:
        data = read_toml(path)
        data.pop("sweep", None)
        cfg = Config.from_dict(data)
    return with_overrides(cfg, overrides or [])


def with_overrides(cfg: Config, overrides: list[str], option: str = "--set") -> Config:
    """Apply ``section.field=value`` strings (values parsed as TOML, else as strings); a malformed one's
    error names ``option``, the command-line option it came from."""
    data = cfg.to_dict()
    for item in overrides:
        key, sep, raw = item.partition("=")
        section, dot, name = key.strip().partition(".")
        if not sep or not dot:
            raise ConfigError(f"{option} {item!r}: must look like section.field=value")
        if section not in data:
            raise ConfigError(f"{section}: unknown section{did_you_mean(section, data)}")
        if name not in data[section]:
            raise ConfigError(f"{section}.{name}: unknown field{did_you_mean(name, data[section])}")
        data[section][name] = _parse_value(raw.strip())
    return Config.from_dict(data)


def _parse_value(raw: str) -> Any:
    if raw.lower() in ("nan", "+nan", "-nan", "inf", "+inf", "-inf"):
        return float(raw)
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw
