"""Packed float64 vectors described once by a named field list.

The compiled kernels read and write flat float64 vectors (a parameter vector, an env's
workspace, a step's info values). A :class:`Layout` is built from an ordered list of
:class:`Field` (name, size, unit, doc); every offset, size, ``info`` key and recording
column is derived from it, so adding a value is one new :class:`Field` where the value is
computed, and a wrong hand-written index cannot happen.

Kernels address fields through ``layout.at``, a namedtuple of start offsets that numba
freezes as compile-time constants (``info[INFO.at.reward_pitch]``).
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

__all__ = ["Field", "Layout", "dict_writer"]


@dataclass(frozen=True)
class Field:
    """One named entry of a packed vector: ``size`` consecutive float64 values."""

    name: str
    unit: str = "-"
    doc: str = ""
    size: int = 1
    label: str | None = None  # its name in a recording series (default: name)

    @property
    def series_label(self) -> str:
        return self.label or self.name


@lru_cache(maxsize=64)
def dict_writer(names: tuple[str, ...]) -> Callable[[dict, Sequence], None]:
    """``write(d, values)``: ``d[names[i]] = values[i]`` for every name, as one unpacking
    assignment (a ValueError if the counts differ).

    Generated once per tuple of names, as ``namedtuple`` generates its class: a hot path
    that fills a copy of a template dict with a row of values (the single env's ``info``
    every step, each sub-env's info dict for SB3) does no Python loop and builds no pairs,
    ~2x faster than ``d.update(zip(names, values))`` or ``dict(zip(names, values))``."""
    targets = "".join(f"d[{name!r}], " for name in names)
    namespace: dict = {}
    exec(f"def write(d, values):\n    ({targets}) = values\n", namespace)
    return namespace["write"]


class Layout:
    """Offsets of named fields in a flat float64 vector, in the order given.

    ``at``: namedtuple of start offsets; ``size``: total length; ``names``: field names;
    ``slice(name)``: the slice of one field; ``unpack(vector)``: a dict of values
    (floats for size-1 fields).
    """

    def __init__(self, name: str, fields: Iterable[Field]):
        self.name = name
        self.fields: tuple[Field, ...] = tuple(fields)
        names = [f.name for f in self.fields]
        if len(set(names)) != len(names):
            raise ValueError(f"layout {name}: duplicate field names in {names}")
        offsets, k = [], 0
        for f in self.fields:
            offsets.append(k)
            k += f.size
        self.size = k
        self.names: tuple[str, ...] = tuple(names)
        self.at = namedtuple(f"{name.title().replace('_', '')}Offsets", names)(*offsets)
        self._slices = {f.name: slice(o, o + f.size) for f, o in zip(self.fields, offsets,
                                                                     strict=True)}

    def __len__(self) -> int:
        return self.size

    def __iter__(self):
        return iter(self.fields)

    def __repr__(self) -> str:
        return f"Layout({self.name!r}, {', '.join(self.names)}; size {self.size})"

    def field(self, name: str) -> Field:
        return self.fields[self.names.index(name)]

    def slice(self, name: str) -> slice:
        return self._slices[name]

    def unpack(self, vector: np.ndarray) -> dict[str, float | np.ndarray]:
        """Field values of one vector: a float for a size-1 field, else a copy of the slice."""
        values = np.asarray(vector)
        return {f.name: (float(values[s.start]) if f.size == 1 else values[s].copy())
                for f, s in ((f, self._slices[f.name]) for f in self.fields)}

    def unpack_rows(self, rows: np.ndarray, index: Sequence[int] | np.ndarray | None = None
                    ) -> dict[str, np.ndarray]:
        """Field values of several vectors (rows of a 2-D array): one array per field."""
        rows = np.asarray(rows)
        if index is not None:
            rows = rows[index]
        return {f.name: rows[:, self._slices[f.name]].copy() if f.size > 1
                else rows[:, self._slices[f.name].start].copy() for f in self.fields}

    def dict_writer(self) -> Callable[[dict, Sequence[float]], None]:
        """:func:`dict_writer` of the field names (``values``: a vector's ``tolist()``;
        every field of size 1)."""
        if any(f.size != 1 for f in self.fields):
            raise ValueError(f"layout {self.name}: dict_writer needs fields of size 1")
        return dict_writer(self.names)

    def pack(self, out: np.ndarray | None = None, **values) -> np.ndarray:
        """A vector with the named fields set (others zero, or left as in ``out``)."""
        unknown = sorted(set(values) - set(self.names))
        if unknown:
            raise KeyError(f"layout {self.name}: no field {unknown[0]!r}")
        vec = np.zeros(self.size) if out is None else out
        for name, value in values.items():
            vec[self._slices[name]] = value
        return vec

    @staticmethod
    def concat(name: str, *blocks: tuple[str, Sequence[Field]]) -> tuple[Layout, dict[str, slice]]:
        """One layout of several named blocks of fields, and the slice of each block."""
        fields, spans, k = [], {}, 0
        for block, block_fields in blocks:
            n = sum(f.size for f in block_fields)
            spans[block] = slice(k, k + n)
            k += n
            fields += list(block_fields)
        return Layout(name, fields), spans
