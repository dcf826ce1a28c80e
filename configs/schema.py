"""Small validation helpers shared by every config loader: each error names the file and the key."""
from __future__ import annotations

import contextlib
import math
import tomllib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

CONFIG_DIR = Path(__file__).resolve().parent


class ConfigError(ValueError):
    """A config file is missing, unreadable, or has a missing, unknown or out-of-range entry."""

    def __init__(self, path: Path | str, key: str, problem: str) -> None:
        self.path = str(path)
        self.key = key
        self.problem = problem
        super().__init__(f"{self.path}: '{key}': {problem}")

    def __reduce__(self) -> tuple[Any, ...]:
        # picklable with its own arguments: a campaign worker that meets a broken file reports this error,
        # not a broken process pool (ValueError's pickling would call __init__ with the message alone)
        return (type(self), (self.path, self.key, self.problem))


def read_toml(path: Path | str) -> dict[str, Any]:
    """Parse a TOML file; a missing file or a syntax error becomes a ConfigError naming the file."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(p, "<file>", "file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(p, "<file>", f"not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:  # TOML is UTF-8
        raise ConfigError(p, "<file>", f"not UTF-8 text: {exc}") from None
    except OSError as exc:
        raise ConfigError(p, "<file>", f"cannot read: {exc.strerror or exc}") from None


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """`over` on top of `base`: tables merge key by key, everything else (arrays included) is replaced."""
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def read_toml_extending(path: Path | str, _seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    """read_toml, where a top-level `extends = "file.toml"` (or a list of them, merged in order; relative to
    this file's folder) names files whose contents this file's keys override: tables merge key by key,
    arrays (e.g. [[obstacles]]) are replaced whole. A file that extends itself, directly or not, is an
    error."""
    p = Path(path).resolve()
    if p in _seen:
        raise ConfigError(path, "extends", "the files extend each other in a circle")
    doc = read_toml(p)
    ext = doc.pop("extends", None)
    if ext is None:
        return doc
    names = [ext] if isinstance(ext, str) else ext
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise ConfigError(path, "extends", f"expected a file name or a list of them, got {ext!r}")
    base: dict[str, Any] = {}
    for n in names:
        base = _merge(base, read_toml_extending(p.parent / n, _seen + (p,)))
    return _merge(base, doc)


_RECORDERS: list[list[tuple[str, str, float, float]]] = []


@contextlib.contextmanager
def recording() -> Iterator[list[tuple[str, str, float, float]]]:
    """Within it, every number and integer a Table checks is recorded as (file, dotted key, lo, hi): the bounds
    the loaders enforce, read back for the parameter metadata (configs.param_metadata)."""
    rec: list[tuple[str, str, float, float]] = []
    _RECORDERS.append(rec)
    try:
        yield rec
    finally:
        _RECORDERS.remove(rec)


class Table:
    """A view of one TOML table that tracks which keys were read, so leftovers (misspelt keys) are errors."""

    def __init__(self, data: Any, path: Path | str, prefix: str = "") -> None:
        self.path = path
        self.prefix = prefix
        if not isinstance(data, dict):
            raise ConfigError(path, prefix or "<root>", "expected a table")
        self.data = data
        self._used: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def _get(self, name: str, default: Any = ...) -> Any:
        if name not in self.data:
            if default is ...:
                raise ConfigError(self.path, self.key(name), "missing")
            return default
        self._used.add(name)
        return self.data[name]

    def raw(self, name: str, default: Any = ...) -> Any:
        """The value as parsed (for types without a helper, e.g. booleans), marked read."""
        return self._get(name, default)

    def has(self, name: str) -> bool:
        return name in self.data

    def table(self, name: str) -> Table:
        return Table(self._get(name), self.path, self.key(name))

    def number(self, name: str, lo: float = -math.inf, hi: float = math.inf, default: Any = ...) -> float:
        """A finite number in [lo, hi]."""
        for rec in _RECORDERS:
            rec.append((str(self.path), self.key(name), lo, hi))
        v = self._get(name, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(self.path, self.key(name), f"expected a number, got {v!r}")
        v = float(v)
        if not math.isfinite(v) or not lo <= v <= hi:
            raise ConfigError(self.path, self.key(name), f"{v} is out of range [{lo}, {hi}]")
        return v

    def integer(self, name: str, lo: int, hi: int, default: Any = ...) -> int:
        for rec in _RECORDERS:
            rec.append((str(self.path), self.key(name), lo, hi))
        v = self._get(name, default)
        if isinstance(v, bool) or not isinstance(v, int):
            raise ConfigError(self.path, self.key(name), f"expected an integer, got {v!r}")
        if not lo <= v <= hi:
            raise ConfigError(self.path, self.key(name), f"{v} is out of range [{lo}, {hi}]")
        return v

    def string(self, name: str, choices: tuple[str, ...] | None = None, default: Any = ...) -> str:
        v = self._get(name, default)
        if not isinstance(v, str):
            raise ConfigError(self.path, self.key(name), f"expected a string, got {v!r}")
        if choices is not None and v not in choices:
            raise ConfigError(self.path, self.key(name), f"{v!r} is not one of {', '.join(choices)}")
        return v

    def vector(self, name: str, n: int, lo: float = -math.inf, hi: float = math.inf) -> list[float]:
        for rec in _RECORDERS:
            rec.append((str(self.path), self.key(name), lo, hi))
        v = self._get(name)
        if not isinstance(v, list) or len(v) != n:
            raise ConfigError(self.path, self.key(name), f"expected a list of {n} numbers, got {v!r}")
        out = []
        for i, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or not lo <= x <= hi:
                raise ConfigError(self.path, f"{self.key(name)}[{i}]", f"{x!r} is not a number in [{lo}, {hi}]")
            out.append(float(x))
        return out

    def rows(self, name: str, width: int, lo: float = -math.inf, hi: float = math.inf,
             default: Any = ...) -> list[list[float]]:
        """A list of rows of `width` finite numbers each (e.g. points or circles); may be empty."""
        v = self._get(name, default)
        if not isinstance(v, list):
            raise ConfigError(self.path, self.key(name), f"expected a list of [{width} numbers] rows, got {v!r}")
        out = []
        for i, row in enumerate(v):
            if not isinstance(row, list) or len(row) != width:
                raise ConfigError(self.path, f"{self.key(name)}[{i}]", f"expected {width} numbers, got {row!r}")
            for j, x in enumerate(row):
                if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or not lo <= x <= hi:
                    raise ConfigError(self.path, f"{self.key(name)}[{i}][{j}]",
                                      f"{x!r} is not a number in [{lo}, {hi}]")
            out.append([float(x) for x in row])
        return out

    def polygons(self, name: str, default: Any = ...) -> list[list[list[float]]]:
        """A list of polygons, each a list of >= 3 [x, y] vertices."""
        v = self._get(name, default)
        if not isinstance(v, list):
            raise ConfigError(self.path, self.key(name), f"expected a list of polygons, got {v!r}")
        sub = Table({f"{i}": poly for i, poly in enumerate(v)}, self.path, self.key(name))
        polys = [sub.rows(f"{i}", 2) for i in range(len(v))]
        for i, poly in enumerate(polys):
            if len(poly) < 3:
                raise ConfigError(self.path, f"{self.key(name)}[{i}]", "a polygon needs at least 3 vertices")
        return polys

    def names(self) -> list[str]:
        """All keys, marking them read (for tables whose keys are data, e.g. derivative names)."""
        self._used.update(self.data)
        return list(self.data)

    def finish(self) -> None:
        """Raise on any key that was never read: a misspelt or unknown entry."""
        extra = sorted(set(self.data) - self._used)
        if extra:
            raise ConfigError(self.path, self.key(extra[0]), "unknown key (misspelt?)")
