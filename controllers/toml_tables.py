"""Reading a scenario's TOML tables: one vocabulary of typed, finite values for every table.

:func:`read_toml` parses a file; :func:`table`, :func:`only_keys`, :func:`number` and
:func:`vector` take a table's entries apart, and :func:`settings` fills a settings dataclass from
a table, its types read from the field defaults. Each refuses in one
:class:`~controllers.ScenarioError` line naming the key; ranges are the callers' to check
(``controllers.scenario``, ``stickslip_mj.closed_loop.scenario``).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import fields
from pathlib import Path
from typing import Any

from controllers.errors import ScenarioError
from controllers.world import MAX_OBSTACLES, Disc


def table(data: dict[str, Any], key: str, required: bool) -> dict[str, Any]:
    """The table ``[key]`` of parsed TOML ({} when absent and not required)."""
    val = data.get(key)
    if val is None:
        if required:
            raise ScenarioError(f"missing [{key}] table")
        return {}
    if not isinstance(val, dict):
        raise ScenarioError(f"[{key}] must be a table")
    return val


def only_keys(tab: dict[str, Any], known: tuple[str, ...], where: str) -> dict[str, Any]:
    """``tab`` itself, after refusing any key not in ``known`` (a ScenarioError naming it)."""
    unknown = sorted(str(k) for k in set(tab) - set(known))
    if unknown:
        raise ScenarioError(f"unknown key {where}.{unknown[0]} (known: {', '.join(known)})")
    return tab


def number(tab: dict[str, Any], key: str, where: str) -> float:
    """``tab[key]`` as a finite float (not a bool), else a ScenarioError naming ``where.key``."""
    if key not in tab:
        raise ScenarioError(f"missing {where}.{key}")
    val = tab[key]
    if not is_finite_number(val):
        raise ScenarioError(f"{where}.{key} must be a finite number, got {short_repr(val)}")
    return float(val)


def is_finite_number(val: object) -> bool:
    """A finite int or float (not a bool); an int too large for a float is not."""
    if isinstance(val, bool) or not isinstance(val, int | float):
        return False
    try:
        return math.isfinite(float(val))
    except OverflowError:
        return False


def short_repr(val: object) -> str:
    """``repr(val)``, cut to 80 characters for a one-line message."""
    text = repr(val)
    return text if len(text) <= 80 else text[:77] + "..."


def vector(tab: dict[str, Any], key: str, where: str, n: int) -> tuple[float, ...]:
    """``tab[key]`` as ``n`` finite floats, else a ScenarioError naming ``where.key``."""
    if key not in tab:
        raise ScenarioError(f"missing {where}.{key}")
    val = tab[key]
    if (
        not isinstance(val, list)
        or len(val) != n
        or not all(is_finite_number(v) for v in val)
    ):
        raise ScenarioError(f"{where}.{key} must be {n} finite numbers, got {short_repr(val)}")
    return tuple(float(v) for v in val)


def settings(cls: type, tab: dict[str, Any], where: str) -> Any:
    """A settings dataclass from a table: unknown keys refused, types from the field defaults.

    Tuple defaults take that many finite numbers, strings a string, booleans true or false,
    integers an integer >= 1 (>= 0 for ``seed``), floats a finite number; ranges are the
    caller's to check. A field with a ``"parse"`` entry in its metadata is read by that
    function ``(value, "where.key")``.
    """
    names = {f.name: f for f in fields(cls)}
    unknown = sorted(set(tab) - set(names))
    if unknown:
        raise ScenarioError(f"unknown key {where}.{unknown[0]} (known: {', '.join(names)})")
    kwargs: dict[str, Any] = {}
    for key, val in tab.items():
        default = names[key].default
        parse = names[key].metadata.get("parse")
        if parse is not None:
            kwargs[key] = parse(val, f"{where}.{key}")
        elif isinstance(default, tuple):
            kwargs[key] = vector(tab, key, where, len(default))
        elif isinstance(default, str):
            if not isinstance(val, str):
                raise ScenarioError(f"{where}.{key} must be a string, got {short_repr(val)}")
            kwargs[key] = val
        elif isinstance(default, bool):
            if not isinstance(val, bool):
                raise ScenarioError(f"{where}.{key} must be true or false, got {short_repr(val)}")
            kwargs[key] = val
        elif isinstance(default, int):
            low = 0 if key == "seed" else 1
            if isinstance(val, bool) or not isinstance(val, int) or val < low:
                raise ScenarioError(f"{where}.{key} must be an integer >= {low}, got "
                                    f"{short_repr(val)}")
            kwargs[key] = val
        else:
            kwargs[key] = number(tab, key, where)
    return cls(**kwargs)


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a scenario TOML file.

    Raises:
        ScenarioError: Missing or unreadable file, not UTF-8, or bad TOML.
    """
    p = Path(path)
    try:
        text = p.read_bytes().decode("utf-8-sig")  # a byte-order mark (some editors) is dropped
    except IsADirectoryError:
        raise ScenarioError(f"scenario {str(p)!r} is a folder; give a scenario TOML file or a "
                            f"shipped scenario's name") from None
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario {str(p)!r}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"scenario {str(p)!r} is not UTF-8 text") from None
    try:
        data = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, ValueError) as exc:  # ValueError: an integer too long
        raise ScenarioError(f"scenario {str(p)!r} is not valid TOML: {exc}") from None
    return data


def workspace_and_obstacles(data: dict[str, Any]) -> tuple[Disc, tuple[Disc, ...]]:
    """``[workspace]`` and ``[[obstacles]]`` as discs (validated as a world by the caller)."""
    ws = only_keys(table(data, "workspace", True), ("center", "radius"), "workspace")
    obstacles = data.get("obstacles", [])
    if not isinstance(obstacles, list) or not all(isinstance(o, dict) for o in obstacles):
        raise ScenarioError("obstacles must be an array of tables [[obstacles]]")
    if len(obstacles) > MAX_OBSTACLES:
        raise ScenarioError(f"{len(obstacles)} obstacles are more than the {MAX_OBSTACLES} a "
                            f"world may have")
    for i, o in enumerate(obstacles):
        only_keys(o, ("center", "radius"), f"obstacles[{i}]")
    discs = tuple(
        Disc(vector(o, "center", f"obstacles[{i}]", 2), number(o, "radius", f"obstacles[{i}]"))
        for i, o in enumerate(obstacles)
    )
    return Disc(vector(ws, "center", "workspace", 2), number(ws, "radius", "workspace")), discs
