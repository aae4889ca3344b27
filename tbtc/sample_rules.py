"""The rules a sample value must follow (LANGUAGE.md §7), in one place, standalone.

Every reader of samples — trace files, ``tbtc monitor``'s stream, :class:`Monitor`,
:class:`BatchMonitor`, the RL reward wrappers — goes through these functions
(via :mod:`tbtc.samples`, which adds file, row and column), and ``tbtc compile
--target python`` prints their source into the generated module.  They need only
``math`` and ``numpy``: nothing here may import tbtc.

A signal is described by a rule tuple ``(name, kind, lo, hi)``, kind one of
``"real"``, ``"int"``, ``"bool"``, bounds ``None`` when undeclared.  The rules:

* a declared signal must have a value; an empty cell or ``null`` is no value;
* a value is a number: an int or float (numpy's too), a 0-d or one-element array,
  or a text holding a decimal number (``"1.5"``, ``" 2e3 "``; no ``_``, no
  non-ASCII digits); a number too large for a 64-bit float is refused;
* true/false (JSON ``true``, Python ``True``, numpy bools, the words ``true`` /
  ``false`` in any case) is a value of a **bool** signal only; for an int or real
  signal it is an error (write 1 or 0, or declare the signal bool);
* NaN and ±∞ are errors;
* a bool value is 0 or 1 — any number equal to them, so ``1.0`` and ``"1.00"`` too;
* an int value is a whole number (``3.0`` is 3; ``0.5`` is an error);
* a value outside the declared bounds is an error unless ``allow`` is set (bool
  signals have no bounds).
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["SampleError", "MissingSignal", "describe", "cell_number", "check_value",
           "one_value", "sample_values", "column_values", "EMBEDDED"]


_FINITE = "a trace holds finite numbers; drop the sample or fill it in"


class SampleError(ValueError):
    """A value breaks a rule: ``message`` says what, ``hint`` what to write instead;
    ``column`` is the signal and ``index`` the sample's position, when known."""

    def __init__(self, message, hint=None, column=None, index=None):
        super().__init__(message)
        self.message, self.hint, self.column, self.index = message, hint, column, index

    def located(self, column, index):
        """The same error at signal ``column``, position ``index`` (kept if already set)."""
        cls = type(self)
        return cls(self.message, self.hint, column if self.column is None else self.column,
                   index if self.index is None else self.index)

    def __str__(self):
        where = []
        if self.index is not None:
            where.append(f"sample {self.index}")
        if self.column is not None:
            where.append(f"signal {self.column!r}")
        text = (", ".join(where) + ": " if where else "") + self.message
        return text + (f" ({self.hint})" if self.hint else "")


class MissingSignal(SampleError, KeyError):
    """A declared signal has no value in a sample or no column in a trace."""

    __str__ = SampleError.__str__


def describe(cell):
    """A value as a message shows it: short, NaN and ±∞ by name, long texts cut."""
    if isinstance(cell, (float, np.floating)) and not math.isfinite(cell):
        return "NaN" if math.isnan(cell) else ("inf" if cell > 0 else "-inf")
    if isinstance(cell, (float, np.floating)):
        return repr(float(cell))
    if isinstance(cell, str):
        text = cell.strip()
        if len(text) > 40 and text.lstrip("+-").isdigit():
            return f"a {len(text.lstrip('+-'))}-digit integer"
        return repr(text) if len(text) <= 40 else repr(text[:30]) + f"… ({len(text)} characters)"
    if isinstance(cell, (int, np.integer)) and not isinstance(cell, (bool, np.bool_)):
        return describe(str(int(cell))) if abs(int(cell)) >= 10 ** 40 else str(int(cell))
    text = repr(cell)
    return text if len(text) <= 40 else text[:30] + "…"


def cell_number(cell, kind):
    """One cell as a float by the rules of its kind (no range check), else SampleError."""
    if isinstance(cell, (bool, np.bool_)):
        if kind == "bool":
            return 1.0 if cell else 0.0
        raise SampleError(f"{bool(cell)!r} is not a number",
                          f"true/false is a value of bool signals only; this one is declared "
                          f"{kind}: write 1 or 0, or declare it bool")
    if cell is None:
        raise SampleError("no value (an empty cell or null)", "every sample needs a value")
    if isinstance(cell, str):
        text = cell.strip()
        if not text:
            raise SampleError("no value (an empty cell or null)", "every sample needs a value")
        if text.lower() in ("true", "false"):
            if kind == "bool":
                return 1.0 if text.lower() == "true" else 0.0
            try:
                cell_number(True, kind)
            except SampleError as err:
                raise SampleError(f"{describe(cell)} is not a number", err.hint) from None
        try:
            if not text.isascii() or "_" in text:
                raise ValueError(text)
            value = float(text)
        except ValueError:
            raise SampleError(f"{describe(cell)} is not a number",
                              "use 0/1 or true/false" if kind == "bool" else None) from None
        if math.isinf(value) and text.lstrip("+-").lower() not in ("inf", "infinity"):
            raise SampleError(f"{describe(cell)} is too large for a 64-bit float",
                              "values must be below about 1.8e308")
        if not math.isfinite(value):
            raise SampleError(f"{describe(cell)} is not allowed", _FINITE)
        return value
    if isinstance(cell, (int, np.integer)):
        try:
            return float(cell)
        except OverflowError:
            raise SampleError(f"{describe(cell)} is too large for a 64-bit float",
                              "values must be below about 1.8e308") from None
    if isinstance(cell, (float, np.floating)):
        return float(cell)
    try:
        arr = np.asarray(cell)
    except Exception:  # noqa: BLE001 - any object: say it is not a number
        arr = None
    if arr is not None and arr.dtype.kind in "biuf" and arr.size == 1:
        return cell_number(arr.reshape(()).item(), kind)
    if arr is not None and arr.dtype.kind in "biuf":
        raise SampleError(f"must be one number, got an array of shape {arr.shape}")
    raise SampleError(f"{describe(cell)} is not a number (it is {type(cell).__name__})")


def check_value(value, rule, allow):
    """Raise SampleError when ``value`` (a float) breaks the rules of its kind or bounds."""
    name, kind, lo, hi = rule
    if not math.isfinite(value):
        raise SampleError(f"{describe(value)} is not allowed", _FINITE)
    if kind == "bool":
        if value != 0.0 and value != 1.0:
            raise SampleError(f"{value!r} is not a bool", "use 0/1 or true/false")
        return
    if kind == "int" and value != math.floor(value):
        raise SampleError(f"{value!r} is not an integer",
                          "the signal is declared int; write a whole number")
    if not allow and lo is not None and not lo <= value <= hi:
        raise SampleError(f"{value!r} is outside the bounds [{lo:g}, {hi:g}] of signal {name!r}",
                          "pass allow_out_of_bounds=True to accept it")


def one_value(cell, rule, allow, index=None):
    """The float value of one cell of signal ``rule = (name, kind, lo, hi)``, checked."""
    try:
        value = cell_number(cell, rule[1])
        check_value(value, rule, allow)
    except SampleError as err:
        raise err.located(rule[0], index) from None
    return value


def _element_of(name):
    """``hx`` for the element ``hx[3]`` of an indexed signal (LANGUAGE.md §10), else None."""
    base, bracket, _ = name.partition("[")
    return base if bracket else None


def _element(sample, name, index):
    """Element ``hx[k]`` of a sample that holds ``hx`` as one sequence of K values."""
    base = _element_of(name)
    k = int(name[len(base) + 1:-1])
    try:
        return sample[base][k]
    except (IndexError, TypeError, KeyError):
        raise SampleError(f"has no element {k}", f"give `{base}` as a sequence of one value "
                          "per element, or the values by name", base, index) from None


def sample_values(sample, rules, allow, index=None):
    """One sample — a mapping name → value, or a sequence in ``rules`` order — as
    checked floats in ``rules`` order."""
    if hasattr(sample, "keys"):
        out = []
        for rule in rules:
            if rule[0] not in sample and _element_of(rule[0]) in sample:
                out.append(one_value(_element(sample, rule[0], index), rule, allow, index))
                continue
            if rule[0] not in sample:
                have = ", ".join(map(repr, sample.keys())) or "none"
                raise MissingSignal(f"no value for signal {rule[0]!r} (the sample has: {have})",
                                    "every declared signal needs a value", rule[0], index)
            out.append(one_value(sample[rule[0]], rule, allow, index))
        return out
    if isinstance(sample, np.ndarray) and sample.ndim != 1:
        raise SampleError(f"must be 1-D (one value per signal), got shape {sample.shape}",
                          None, None, index)
    try:
        cells = list(sample)
    except TypeError:
        raise SampleError(f"a sample is a mapping or a sequence of values, not "
                          f"{type(sample).__name__}", None, None, index) from None
    if len(cells) != len(rules):
        raise SampleError(f"has shape ({len(cells)},); expected ({len(rules)},): one value "
                          f"per signal ({', '.join(r[0] for r in rules)})", None, None, index)
    return [one_value(c, r, allow, index) for c, r in zip(cells, rules)]


def _numbers(values, rule):
    """A column as float64: in one numpy call when it holds plain numbers, else cell by cell;
    a cell that is not a number gives ``(the values before it, its SampleError)``."""
    kind = rule[1]
    if not isinstance(values, (list, tuple, np.ndarray)):
        values = np.asarray(values)
    if isinstance(values, np.ndarray):
        if values.ndim != 1:
            raise SampleError(f"has shape {values.shape}; expected one value per sample")
        if values.dtype.kind in "iuf":
            return values.astype(np.float64)
        if values.dtype.kind == "b":
            if kind != "bool" and values.size:
                try:
                    cell_number(bool(values[0]), kind)
                except SampleError as err:
                    raise err.located(rule[0], 0) from None
            return values.astype(np.float64)
        if values.dtype.kind not in "OUS":
            raise SampleError(f"has dtype {values.dtype}; a signal's values are plain numbers",
                              "store one 1-D int or float array per signal")
        values = values.tolist()
    elif all(t is float or t is int for t in set(map(type, values))):
        try:
            return np.array(values, dtype=np.float64)
        except OverflowError:       # an int beyond float64: cell by cell names it
            pass
    out = np.empty(len(values))
    for i, cell in enumerate(values):
        try:
            out[i] = cell_number(cell, kind)
        except SampleError as err:
            return out[:i], err.located(rule[0], i)
    return out


def column_values(values, rule, allow):
    """A whole column of signal ``rule`` as a checked float64 array; the first bad value,
    in sample order, raises the SampleError that :func:`one_value` would give it."""
    name, kind, lo, hi = rule
    try:
        arr = _numbers(values, rule)
    except SampleError as err:
        raise err.located(name, None) from None
    arr, unreadable = arr if isinstance(arr, tuple) else (arr, None)
    bad = ~np.isfinite(arr)
    if kind == "bool":
        bad |= (arr != 0.0) & (arr != 1.0)
    else:
        if kind == "int":
            bad |= arr != np.floor(arr)
        if not allow and lo is not None:
            bad |= (arr < lo) | (arr > hi)
    if bad.any():
        i = int(np.argmax(bad))
        try:
            check_value(float(arr[i]), rule, allow)
        except SampleError as err:
            raise err.located(name, i) from None
    if unreadable is not None:
        raise unreadable
    return arr


# what the generated module holds, in order (tbtc.codegen.python prints their source)
EMBEDDED = ("_FINITE", "SampleError", "MissingSignal", "describe", "cell_number",
            "check_value", "_element_of", "_element",
            "one_value", "sample_values", "_numbers", "column_values")
