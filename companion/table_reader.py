"""Reading one TOML table with errors that name the file, the table and the key.

Shared by the scenario schema (``companion.config``) and the emulator's own sections.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from typing import Any

from companion.errors import ConfigError

Vec3 = tuple[float, float, float]

class TableReader:
    """Reads one TOML table, naming ``file: [section].key`` in every error.

    Each ``get_*`` consumes a key; :meth:`done` rejects whatever was not consumed.
    """

    def __init__(self, path: str, section: str, table: Any) -> None:
        self.path = path
        self.section = section
        if not isinstance(table, Mapping):
            raise ConfigError(path, f"[{section}]", f"must be a table, got {table!r}")
        self._table: Mapping[str, Any] = table
        self._seen: set[str] = set()
        self._sections: set[str] = set()  # the names read as tables

    def key(self, name: str) -> str:
        return f"[{self.section}].{name}" if self.section else name

    def table_name(self, name: str) -> str:
        """``[section.name]``: the header of the table ``name`` in this one."""
        return f"[{self.section}.{name}]" if self.section else f"[{name}]"

    def error(self, name: str, problem: str) -> ConfigError:
        return ConfigError(self.path, self.key(name), problem)

    def has(self, name: str) -> bool:
        return name in self._table

    def _raw(self, name: str, default: Any) -> Any:
        self._seen.add(name)
        if name in self._table:
            return self._table[name]
        if default is REQUIRED:
            # a misspelt key is both unknown and, under its right name, missing: say so
            # here, where the missing one is found first
            near = difflib.get_close_matches(name, sorted(set(self._table) - self._seen), n=1)
            hint = f" ({self.key(near[0])} is given: misspelt?)" if near else ""
            raise self.error(name, "is required" + hint)
        return default

    def get_float(
        self,
        name: str,
        default: Any = None,
        *,
        positive: bool = False,
        non_negative: bool = False,
        low: float | None = None,
        high: float | None = None,
    ) -> float:
        value = self._raw(name, REQUIRED if default is None else default)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(name, f"must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise self.error(name, f"must be finite, got {value!r}")
        if positive and value <= 0.0:
            raise self.error(name, f"must be > 0, got {value!r}")
        if non_negative and value < 0.0:
            raise self.error(name, f"must be >= 0, got {value!r}")
        if low is not None and value < low:
            raise self.error(name, f"must be >= {low}, got {value!r}")
        if high is not None and value > high:
            raise self.error(name, f"must be <= {high}, got {value!r}")
        return value

    def get_int(self, name: str, default: Any = None, *, low: int | None = None,
                high: int | None = None) -> int:
        value = self._raw(name, REQUIRED if default is None else default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(name, f"must be an integer, got {value!r}")
        if low is not None and value < low:
            raise self.error(name, f"must be >= {low}, got {value!r}")
        if high is not None and value > high:
            raise self.error(name, f"must be <= {high}, got {value!r}")
        return value

    def get_bool(self, name: str, default: Any = None) -> bool:
        value = self._raw(name, REQUIRED if default is None else default)
        if not isinstance(value, bool):
            raise self.error(name, f"must be true or false, got {value!r}")
        return value

    def get_str(self, name: str, default: Any = None, *, choices: tuple[str, ...] = ()) -> str:
        value = self._raw(name, REQUIRED if default is None else default)
        if not isinstance(value, str):
            raise self.error(name, f"must be a string, got {value!r}")
        if choices and value not in choices:
            raise self.error(name, f"must be one of {', '.join(choices)}, got {value!r}")
        return value

    def get_vec3(self, name: str, default: Any = None) -> Vec3:
        value = self._raw(name, REQUIRED if default is None else default)
        if (
            not isinstance(value, list | tuple)
            or len(value) != 3
            or any(isinstance(v, bool) or not isinstance(v, int | float) for v in value)
        ):
            raise self.error(name, f"must be 3 numbers [north, east, down], got {value!r}")
        out = (float(value[0]), float(value[1]), float(value[2]))
        if not all(math.isfinite(v) for v in out):
            raise self.error(name, f"must be finite, got {value!r}")
        return out

    def get_table(self, name: str) -> Any:
        self._sections.add(name)
        return self._raw(name, {})

    def done(self) -> None:
        extra = sorted(set(self._table) - self._seen)
        if not extra:
            return
        name, value = extra[0], self._table[extra[0]]
        if isinstance(value, Mapping):  # a table: a section, misspelt or not ours
            near = difflib.get_close_matches(name, sorted(self._sections), n=1)
            hint = f" ({self.table_name(near[0])} is a section: misspelt?)" if near else ""
            raise ConfigError(self.path, self.table_name(name), "unknown section" + hint)
        raise self.error(name, f"unknown key (value {value!r})")


REQUIRED = object()
