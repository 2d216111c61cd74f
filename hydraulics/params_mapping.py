"""Hydraulic parameters as a TOML-layout mapping and as TOML text.

:func:`params_from_mapping` builds :class:`hydraulics.params.HSDParams` from
``{section: {key: value}}`` (every key optional, unknown keys refused);
:func:`dumps_params` writes the text of a parameter file, every value with its SI unit
and source. Reading and writing the files is :mod:`rbs_hsd.files`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from hydraulics.params import OPERATING_META, SECTIONS, HSDParams
from rbs_base.errors import InputFileError, ParameterError


def _toml_value(v: Any) -> str:
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(float(v))


def dumps_params(params: HSDParams | None = None) -> str:
    """TOML text of ``params`` (default: the defaults), every value with unit and source."""
    params = HSDParams() if params is None else params
    lines = [
        "# rbs-hsd hydraulic parameters (one leg: actuator + shock damper).",
        "# SI units; pressures are gauge unless the unit says absolute.",
        "# Any key may be left out: it keeps its default. Unknown keys are an error.",
        "",
    ]
    for name, cls in SECTIONS.items():
        comp = getattr(params, name)
        lines.append(f"[{name}]")
        for f in dataclasses.fields(cls):
            lines.append(
                f"{f.name} = {_toml_value(getattr(comp, f.name))}"
                f"  # [{f.metadata['unit']}] {f.metadata['source']}"
            )
        lines.append("")
    lines.append("[operating]")
    m = OPERATING_META["p_B0"]
    lines.append(f"p_B0 = {_toml_value(params.p_B0)}  # [{m['unit']}] {m['source']}")
    return "\n".join(lines) + "\n"


def params_from_mapping(data: Mapping[str, Any], *, source: str = "parameters") -> HSDParams:
    """Build HSDParams from a TOML-layout mapping; missing keys keep their defaults.

    Parameters
    ----------
    data : Mapping
        ``{section: {key: value}}`` as in :func:`dumps_params` (sections of
        :data:`SECTIONS` plus ``operating`` for ``p_B0``); numbers in SI units
        (pressures Pa gauge), ``inductance`` a string.
    source : str
        Name of the input (e.g. the file path) used in error messages.

    Returns
    -------
    HSDParams
        The defaults with the given values replaced, validated.

    Raises
    ------
    InputFileError
        Unknown section or key, or a value of the wrong type (message names ``source``).
    ParameterError
        A non-physical value (message names ``source`` and the field).
    """
    changes: dict[str, Any] = {}
    known = set(SECTIONS) | {"operating"}
    for section, body in data.items():
        if section not in known and not isinstance(body, Mapping):
            hint = " (p_B0 goes under [operating])" if section == "p_B0" else ""
            raise InputFileError(
                f"{source}: unknown top-level key '{section}'; every key belongs in a "
                f"section {sorted(known)}{hint}"
            )
        if section not in known:
            raise InputFileError(
                f"{source}: unknown section [{section}]; allowed: {sorted(known)}"
            )
        if not isinstance(body, Mapping):
            raise InputFileError(f"{source}: '{section}' must be a table [{section}]")
        if section == "operating":
            names = {"p_B0"}
        else:
            names = {f.name for f in dataclasses.fields(SECTIONS[section])}
        for key, value in body.items():
            if key not in names:
                raise InputFileError(
                    f"{source}: unknown key '{key}' in [{section}]; allowed: {sorted(names)}"
                )
            if key == "inductance":
                if not isinstance(value, str):
                    raise InputFileError(f"{source}: [{section}] {key} must be a string")
            elif isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InputFileError(
                    f"{source}: [{section}] {key} = {value!r} must be a number"
                )
            else:
                value = float(value)
            changes[f"{section}.{key}"] = value
    try:
        return HSDParams().replace(**changes)
    except ParameterError as exc:
        raise ParameterError(f"{source}: {exc}") from exc


__all__ = ["dumps_params", "params_from_mapping"]
