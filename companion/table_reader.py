"""Reading one TOML table with errors that name the file, the table and the key.

Shared by the scenario schema (``companion.config``) and the emulator's own sections.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from companion.errors import ConfigError

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class Bound:
    """The greatest magnitude a kind of number may have in a config (an assumption)."""

    limit: float
    unit: str  # as the error message gives it after the limit: " m", "" for none
    kind: str  # what the message names: "the bound on <kind>"


# Assumed bounds on a config's numbers (README, "Assumptions"). MAVLink carries positions
# and velocities as float32: a finite value past 3.4e38 crashed the emulator's msg.pack,
# and one far below that keeps no resolution a docking can use.
# - positions (offsets, depths) within 100 km of the origin on each axis, where float32
#   still has 7.8 mm steps (at 1e6 m they are 6.3 cm, a tenth of the paper's mouth radius);
POSITION = Bound(1.0e5, " m", "positions")
# - speeds (the vehicle's, the current's, the dock's drift) at most 5 m/s: REMUS-class
#   vehicles make 2-3 m/s; a faster vehicle, or a current it cannot stem, is not the
#   docking this project models;
SPEED = Bound(5.0, " m/s", "speeds")
# - angles (headings, directions) within one turn either way: past that a heading is a
#   typo, and one of 1e300 deg even loses its angle in the conversion to radians;
ANGLE = Bound(360.0, " deg", "angles")
# - any other number at most a million of its unit: 1000 km, 11.6 days, far past any
#   docking, far inside float32 and within time_boot_ms (uint32 ms: 49.7 days).
ANY = Bound(1.0e6, "", "any number")
# - and a number that must be positive at least a millionth of its unit, the mirror of that
#   bound: a heading-rate limit of 1e-320 deg/s (positive, subnormal) made the planner's
#   turning radius infinite and ended in a NaN traceback
POSITIVE_MIN = 1.0e-6


class TableReader:
    """Reads one TOML table, naming ``file: [section].key`` in every error.

    Each ``get_*`` consumes a key; :meth:`done` rejects whatever was not consumed.

    A required key a ``get_*`` finds missing is raised by :meth:`done` (or by the next
    table read), not at once: only when the section's parser has read every key it knows
    are the given keys not read exactly the unknown ones, the only ones the error may
    name as the missing key misspelt (raised at once, it named a valid key read later:
    ``heave_max is required (accel_max is given: misspelt?)``). From the missing key on,
    a ``get_*`` only marks its key read and returns a placeholder of its type (NaN for
    numbers), checking nothing: the first error in read order still wins, as when the
    missing key was raised at once. So a parser calls :meth:`done` before it checks or
    uses what it read, and reads its own keys before its tables (a table read raises a
    missing key at once: no section is parsed for a reader whose error is pending).
    """

    def __init__(self, path: str, section: str, table: Any) -> None:
        self.path = path
        self.section = section
        if not isinstance(table, Mapping):
            raise ConfigError(path, f"[{section}]", f"must be a table, got {table!r}")
        self._table: Mapping[str, Any] = table
        self._seen: set[str] = set()
        self._sections: set[str] = set()  # the names read as tables
        self._missing: str | None = None  # the first required key a get_* found missing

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
        """A value read at once (a table, parsed as its own section before this one's
        :meth:`done`): a missing key pending is raised first, a missing required one here."""
        self._raise_missing()
        self._seen.add(name)
        if name in self._table:
            return self._table[name]
        if default is REQUIRED:
            # the keys not yet read include the valid ones read later: with today's
            # sections none is near a required table's name ([start], [dock])
            raise self._required(name, set(self._table) - self._seen)
        return default

    def _value(self, name: str, default: Any) -> Any:
        """The value a ``get_*`` checks, or ``_PENDING`` from a missing required key on."""
        self._seen.add(name)
        if self._missing is not None:
            return _PENDING
        if name in self._table:
            return self._table[name]
        if default is None:
            self._missing = name
            return _PENDING
        return default

    def _raise_missing(self) -> None:
        if self._missing is None:
            return
        # a misspelt key is both unknown and, under its right name, missing: say so here,
        # where every key the parser knows is read and what is left is unknown (a table is
        # no misspelt number: the sections a reader of sections reads later are tables)
        raise self._required(self._missing, {k for k in set(self._table) - self._seen
                                             if not _is_table(self._table[k])})

    def _required(self, name: str, misspelt_candidates: set[str]) -> ConfigError:
        """``name`` is required, with the closest of the candidates named as its typo."""
        near = difflib.get_close_matches(name, sorted(misspelt_candidates), n=1)
        hint = f" ({self.key(near[0])} is given: misspelt?)" if near else ""
        return self.error(name, "is required" + hint)

    def get_float(
        self,
        name: str,
        default: Any = None,
        *,
        positive: bool = False,
        non_negative: bool = False,
        low: float | None = None,
        high: float | None = None,
        bound: Bound = ANY,
    ) -> float:
        value = self._value(name, default)
        if value is _PENDING:
            return math.nan
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(name, f"must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise self.error(name, f"must be finite, got {value!r}")
        if positive and value <= 0.0:
            raise self.error(name, f"must be > 0, got {value!r}")
        if positive and value < POSITIVE_MIN:
            raise self.error(name, f"must be >= {POSITIVE_MIN:g} (a millionth of its unit: "
                                   f"smaller is no physical value), got {value!r}")
        if non_negative and value < 0.0:
            raise self.error(name, f"must be >= 0, got {value!r}")
        if low is not None and value < low:
            raise self.error(name, f"must be >= {low}, got {value!r}")
        if high is not None and value > high:
            raise self.error(name, f"must be <= {high}, got {value!r}")
        if abs(value) > bound.limit:
            side = f"<= {bound.limit:g}" if value > 0.0 else f">= {-bound.limit:g}"
            raise self.error(name, f"must be {side}{bound.unit} (the bound on {bound.kind}), "
                                   f"got {value!r}")
        return value

    def get_int(self, name: str, default: Any = None, *, low: int | None = None,
                high: int | None = None) -> int:
        value = self._value(name, default)
        if value is _PENDING:
            return 0
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(name, f"must be an integer, got {value!r}")
        if low is not None and value < low:
            raise self.error(name, f"must be >= {low}, got {value!r}")
        if high is not None and value > high:
            raise self.error(name, f"must be <= {high}, got {value!r}")
        return value

    def get_bool(self, name: str, default: Any = None) -> bool:
        value = self._value(name, default)
        if value is _PENDING:
            return False
        if not isinstance(value, bool):
            raise self.error(name, f"must be true or false, got {value!r}")
        return value

    def get_str(self, name: str, default: Any = None, *, choices: tuple[str, ...] = ()) -> str:
        value = self._value(name, default)
        if value is _PENDING:
            return ""
        if not isinstance(value, str):
            raise self.error(name, f"must be a string, got {value!r}")
        if choices and value not in choices:
            raise self.error(name, f"must be one of {', '.join(choices)}, got {value!r}")
        return value

    def get_vec3(self, name: str, default: Any = None, *, bound: Bound = POSITION) -> Vec3:
        value = self._value(name, default)
        if value is _PENDING:
            return (math.nan, math.nan, math.nan)
        if (
            not isinstance(value, list | tuple)
            or len(value) != 3
            or any(isinstance(v, bool) or not isinstance(v, int | float) for v in value)
        ):
            raise self.error(name, f"must be 3 numbers [north, east, down], got {value!r}")
        out = (float(value[0]), float(value[1]), float(value[2]))
        if not all(math.isfinite(v) for v in out):
            raise self.error(name, f"must be finite, got {value!r}")
        if any(abs(v) > bound.limit for v in out):
            raise self.error(name, f"must be within +-{bound.limit:g}{bound.unit} on each axis "
                                   f"(the bound on {bound.kind}), got {value!r}")
        return out

    def get_table(self, name: str) -> Any:
        self._sections.add(name)
        return self._raw(name, {})

    def done(self) -> None:
        """Raise a missing required key, else the first key (or table) not read."""
        self._raise_missing()
        extra = sorted(set(self._table) - self._seen)
        if not extra:
            return
        name, value = extra[0], self._table[extra[0]]
        if isinstance(value, Mapping):  # a table: a section, misspelt or not ours
            near = difflib.get_close_matches(name, sorted(self._sections), n=1)
            hint = f" ({self.table_name(near[0])} is a section: misspelt?)" if near else ""
            raise ConfigError(self.path, self.table_name(name), "unknown section" + hint)
        raise self.error(name, f"unknown key (value {value!r})")


def _is_table(value: Any) -> bool:
    """A TOML table or array of tables: a section, never a number's misspelling."""
    return isinstance(value, Mapping) or (
        isinstance(value, list) and bool(value) and all(isinstance(v, Mapping) for v in value))


REQUIRED = object()  # a table ``_raw`` must find (the ``get_*`` take ``None`` for it)
_PENDING = object()  # what ``_value`` gives from a missing required key on
