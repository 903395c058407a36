"""Trajectory CSV files: the bounded line reader, the column options and the trajectory columns.

The format (:meth:`geogait.data.trajectory.Trajectory.from_csv` documents
it in full): a header line of column names, then one line of numbers per
sample; SE(2) trials have the columns ``t,x,y,theta,<shapes>[,cost]``, with
``cmd_<shape name>`` columns for commanded set-points and an
``interpolated`` column for samples filled in across a gap; R^k trials use
the group's pose names; SE(3) trials have no column form (npz only).

* :func:`read_csv_rows` reads any numeric CSV one physical line at a time,
  with bounded line and field sizes (:data:`MAX_CSV_LINE_CHARS`,
  :data:`MAX_CSV_FIELD_CHARS`) and messages that name the line and column;
  the midline reader (:mod:`geogait.data.midline_io`) uses it too.
* :class:`CsvColumns` is the frozen option bag of the column names
  (``time``, the pose columns, ``shape``, ``cost``, the delimiter and the
  commanded prefix), with ``to_dict`` / ``from_dict``.
* :func:`read_trajectory_csv` gives the arrays of a trajectory CSV as
  :class:`~geogait.data.trajectory.Trajectory` keywords;
  :func:`write_trajectory_csv` writes one.
"""

from __future__ import annotations

import csv
import dataclasses
import os
import re
from typing import Any, Sequence

import numpy as np

from geogait.data.checks import TrajectoryError, _describe_nonfinite, _resolve_group
from geogait.data.fileio import atomic_writer, check_text_file
from geogait.lie.groups import LieGroup
from geogait.options import Options

__all__ = ["COMMANDED_PREFIX", "INTERPOLATED_COLUMN", "MAX_CSV_LINE_CHARS", "MAX_CSV_FIELD_CHARS", "CsvColumns",
           "read_csv_rows", "read_trajectory_csv", "write_trajectory_csv"]

#: Prefix of the CSV columns holding commanded set-points: ``cmd_<shape name>``.
COMMANDED_PREFIX = "cmd_"
#: CSV column of the samples filled in across a gap (0 measured, 1 filled in; :attr:`geogait.data.trajectory.Trajectory.interpolated`).
INTERPOLATED_COLUMN = "interpolated"

#: Longest CSV line read, in characters. A row of numbers needs about 25
#: characters per column, so 1 Mi characters allows some 40 000 columns; a
#: longer "line" is a binary file, or a stray quote that swallowed the file.
#: Lines are read with this bound, so a broken file never fills the memory.
MAX_CSV_LINE_CHARS = 1 << 20
#: Longest CSV field (a header name or a number), in characters. ``repr`` of
#: a float has at most 24 characters and column names are short; a longer
#: field is a quoting or delimiter error. (The csv module's own limit, 128 Ki
#: characters, would report a stray quote only after swallowing that much.)
MAX_CSV_FIELD_CHARS = 256
#: How much of an offending line an error message quotes, in characters.
_CSV_QUOTE_CHARS = 80
#: Characters stripped from both ends of a header name: white space, quotes
#: (``"cost"`` written by tools that quote already-quoted names) and the
#: byte-order mark U+FEFF (Excel, PowerShell; also when files are pasted
#: together, so it may stand before any name).
_HEADER_STRIP = " \t\ufeff\"'"


#: Bytes that are not UTF-8, as the ``surrogateescape`` error handler decodes them.
_UNDECODED = re.compile("[\udc80-\udcff]")


def _blank(row: list[str]) -> bool:
    return not row or (len(row) == 1 and not row[0].strip())


def _clean_name(name: str) -> str:
    """A header name without surrounding white space, quotes and byte-order marks."""
    return name.strip(_HEADER_STRIP)


def _column_key(name: Any) -> str:
    """The key under which header names and role names are matched: cleaned, case-folded."""
    return _clean_name(str(name)).casefold()


def _excerpt(text: str) -> str:
    """At most :data:`_CSV_QUOTE_CHARS` characters of ``text``, as a repr."""
    if len(text) <= _CSV_QUOTE_CHARS:
        return repr(text)
    return repr(text[:_CSV_QUOTE_CHARS]) + f" ... ({len(text)} characters)"


def _column_label(field: int, header) -> str:
    """``column N`` (1-based) of a CSV line, with the header's name for it when known."""
    label = f"column {field + 1}"
    return label + (f" ({header[field]!r})" if header is not None and field < len(header) else "")


def _unbalanced_quote(text: str) -> int | None:
    """0-based character position of the quote left open at the end of ``text``, or None."""
    open_at = None
    for i, ch in enumerate(text):
        if ch == '"':
            open_at = i if open_at is None else None
    return open_at


def _split_line(text: str, number: int, delimiter: str, header: list[str] | None, where: str) -> list[str]:
    """The fields of line ``number`` (without its line end); refuses undecoded bytes, NUL and bad quoting."""
    undecoded = _UNDECODED.search(text)
    if undecoded is not None:
        bad = undecoded.start()
        raise TrajectoryError(
            f"{where}: line {number}, column {bad + 1}: byte "
            f"0x{ord(text[bad]) - 0xDC00:02x} is not UTF-8 text; save the file as "
            f"UTF-8 (or plain ASCII) CSV"
        )
    if "\x00" in text:
        raise TrajectoryError(
            f"{where}: line {number}, column {text.index(chr(0)) + 1}: NUL byte; the "
            f"file is binary, or UTF-16 text: save it as UTF-8 CSV"
        )
    try:
        # without quotes, csv's split is the plain split on the delimiter (fast path)
        row = text.split(delimiter) if '"' not in text else \
            next(csv.reader([text], delimiter=delimiter, strict=True), [])
    except csv.Error as exc:
        pos = _unbalanced_quote(text)
        if pos is not None:
            col = _column_label(text[:pos].count(delimiter), header)
            raise TrajectoryError(
                f"{where}: line {number}, {col}, character {pos + 1}: "
                f"unbalanced quote in {_excerpt(text)}; close the quote or remove it"
            ) from None
        raise TrajectoryError(
            f"{where}: line {number}: malformed CSV ({exc}) in {_excerpt(text)}; "
            f"fix the quoting of that line"
        ) from None
    return row


def read_csv_rows(path: str | os.PathLike, delimiter: str, where: str
                  ) -> tuple[list[str] | None, list[list[str]], list[int]]:
    """The cleaned header, the data rows and their line numbers, one physical line at a time.

    Each physical line is parsed on its own (numeric CSV has no multi-line
    fields), so a stray quote cannot swallow the rest of the file: it is
    reported as ``line N, column C: unbalanced quote``. Lines and fields are
    bounded (:data:`MAX_CSV_LINE_CHARS`, :data:`MAX_CSV_FIELD_CHARS`), and
    so is the file (:func:`geogait.data.fileio.check_text_file`: every row is
    kept); bytes that are not UTF-8 are reported with their line and column;
    messages quote at most 80 characters of a line.

    Parameters
    ----------
    path : path-like
        The CSV file.
    delimiter : str
        One character other than a quote or a line break.
    where : str
        What is reading (the start of every message).

    Returns
    -------
    header : list of str or None
        The header names without surrounding white space, quotes and
        byte-order marks; None for a file without a non-blank line.
    rows : list of list of str
        The data lines' fields (blank lines skipped).
    lines : list of int
        The 1-based line number of each row.

    Raises
    ------
    TrajectoryError
        A bad delimiter, or a malformed file (see above). ``OSError`` (a
        missing file, a directory) propagates as it is.
    """
    if not isinstance(delimiter, str) or len(delimiter) != 1 or delimiter in '"\r\n':
        raise TrajectoryError(
            f"{where}: delimiter must be one character other than a quote or a line break, "
            f"got {delimiter!r}; pass e.g. delimiter=',' or ';'"
        )
    header: list[str] | None = None
    rows: list[list[str]] = []
    lines: list[int] = []
    # OSError (a missing file, a directory) propagates as it is, like open()'s
    if os.path.isfile(path):  # every row is kept: the file may not exceed the read limit (GEOGAIT_MAX_READ_MB)
        check_text_file(path, where=where, error=TrajectoryError)
    with open(path, encoding="utf-8-sig", errors="surrogateescape", newline=None) as fh:
        number = 0
        while True:
            text = fh.readline(MAX_CSV_LINE_CHARS + 1)
            if not text:
                break
            number += 1
            if len(text) > MAX_CSV_LINE_CHARS and not text.endswith("\n"):
                raise TrajectoryError(
                    f"{where}: line {number} is longer than {MAX_CSV_LINE_CHARS} characters "
                    f"(it starts {_excerpt(text)}); is this a CSV text file, and is every "
                    f"quote closed?"
                )
            row = _split_line(text.rstrip("\n"), number, delimiter, header, where)
            if _blank(row):
                continue
            long = None if len(text) <= MAX_CSV_FIELD_CHARS else next(
                (j for j, f in enumerate(row) if len(f) > MAX_CSV_FIELD_CHARS), None)
            if long is not None:
                raise TrajectoryError(
                    f"{where}: line {number}, {_column_label(long, header)}: a field of {len(row[long])} characters "
                    f"(more than {MAX_CSV_FIELD_CHARS}), starting {_excerpt(row[long])}; is "
                    f"the delimiter right (it is {delimiter!r}) and every quote closed?"
                )
            if header is None:
                header = [_clean_name(name) for name in row]
                continue
            if len(row) != len(header):
                raise TrajectoryError(
                    f"{where}: line {number} has {len(row)} fields, expected "
                    f"{len(header)} (one per header column); fix or remove that line "
                    f"(delimiter is {delimiter!r})"
                )
            rows.append(row)
            lines.append(number)
    return header, rows, lines


def _header_index(header: list[str], where: str) -> dict[str, int]:
    """Matching key (:func:`_column_key`) -> column index; refuses names that collide."""
    index: dict[str, int] = {}
    for i, name in enumerate(header):
        key = _column_key(name)
        if key in index:
            j = index[key]
            same = header[j] == name
            raise TrajectoryError(
                f"{where}: the header names column {name!r} twice (columns {j + 1} and "
                f"{i + 1})" + ("" if same else f" ({header[j]!r} and {name!r} differ only in "
                                               f"case, quotes or spaces)")
                + "; column names must be unique: rename one of them"
            )
        index[key] = i
    return index


def _require_column(name: str, role: str, index: dict[str, int], header: list[str],
                    delimiter: str, where: str) -> None:
    if isinstance(name, str) and _column_key(name) in index:
        return
    hint = ""
    if len(header) == 1:
        hint = (f" (only one column was found: is the delimiter right? it is "
                f"{delimiter!r}; pass delimiter=...)")
    raise TrajectoryError(
        f"{where}: missing column {name!r} (for {role}); the columns present are "
        f"{header}{hint}; "
        + ("pass pose=[<column names>] to use other pose columns" if role.startswith("pose ")
           else f"pass {role}=<column name> to use another column")
    )


def _parse_numbers(rows: list[list[str]], lines: list[int], cols: list[int],
                   header: list[str], where: str, empty_is_nan: bool = False) -> np.ndarray:
    """Convert the selected columns to floats; name the first bad cell (``empty_is_nan``: blank cells are NaN)."""
    if not rows:
        return np.empty((0, len(cols)))
    cells = np.array(rows, dtype=str)[:, cols]
    if empty_is_nan:
        cells = np.where(np.char.strip(cells) == "", "nan", cells)
    try:
        return cells.astype(float)
    except ValueError:
        pass
    # slow path, only to locate the offending cell
    out = np.empty(cells.shape)
    for i, row in enumerate(cells.tolist()):
        for j, text in enumerate(row):
            try:
                out[i, j] = float(text)
            except ValueError:
                shown = "an empty field" if not text.strip() else repr(text.strip())
                raise TrajectoryError(
                    f"{where}: line {lines[i]}, column {header[cols[j]]!r} holds "
                    f"{shown}, not a number; fix the value or remove the line"
                ) from None
    return out


def _csv_pose_columns(group: LieGroup, x: str, y: str, theta: str,
                      pose: Sequence[str] | None, where: str) -> dict[str, str]:
    """Role -> column name of the pose columns for ``group`` (see :meth:`geogait.data.trajectory.Trajectory.from_csv`)."""
    if group.pose_names is None:
        raise TrajectoryError(
            f"{where}: {group.name} poses of shape {group.pose_shape} have no CSV column "
            f"form; store the trial with Trajectory.save_npz and read it with "
            f"Trajectory.load_npz"
        )
    if pose is not None:
        cols = [pose] if isinstance(pose, str) else list(pose)
        if len(cols) != len(group.pose_names):
            raise TrajectoryError(
                f"{where}: pose lists {len(cols)} column(s) {cols} for the "
                f"{len(group.pose_names)} {group.name} pose components "
                f"{list(group.pose_names)}; name one column per component"
            )
        return {f"pose {name}": col for name, col in zip(group.pose_names, cols)}
    rename = {"x": x, "y": y, "theta": theta}
    roles = {}
    for name in group.pose_names:
        # the historical roles x/y/theta keep their keyword; others are set by pose=
        roles[name if name in rename else f"pose {name}"] = rename.get(name, name)
    return roles




# --------------------------------------------------------------------------
# the column options
# --------------------------------------------------------------------------

def _names(value: Any, field: str, none_ok: bool) -> tuple[str, ...] | None:
    """A column name or a sequence of them as a tuple of names (None stays None when allowed)."""
    if value is None and none_ok:
        return None
    names = (value,) if isinstance(value, str) else value
    if isinstance(names, (list, tuple)) and all(isinstance(n, str) for n in names):
        return tuple(names)
    raise TrajectoryError(f"CsvColumns: {field} must be a column name or a list of column names"
                          + (" (or None)" if none_ok else "") + f", got {value!r}")


@dataclasses.dataclass(frozen=True)
class CsvColumns(Options):
    """The column options of a trajectory CSV: which column holds what (a frozen option bag).

    :meth:`geogait.data.trajectory.Trajectory.from_csv` and
    :func:`geogait.data.recording.recording_from_csv` take these options as
    keywords or as one ``columns=CsvColumns(...)``. Header names are matched
    after removing surrounding white space, quotes and byte-order marks, and
    ignoring case.

    Parameters
    ----------
    time : str
        The column of the time stamps, in seconds (default ``"t"``).
    x, y, theta : str
        The SE(2) pose columns (body lengths, body lengths, radians); ``x``
        and ``y`` also rename the first two pose columns of R^k.
    shape : str, sequence of str or None
        The shape (joint) columns, in the order wanted; None (default): every
        column not named otherwise, in file order.
    cost : str, False or None
        The cost-rate column; None (default): a column named ``cost`` if
        there is one; False: no cost column (``cost`` is then a joint).
    delimiter : str
        The field delimiter, one character other than a quote or a line
        break (default ``","``).
    pose : str, sequence of str or None
        The pose columns in the group's component order, instead of ``x``,
        ``y``, ``theta``.
    commanded_prefix : str or None
        Columns ``<prefix><shape column>`` hold the commanded set-points of
        the actuated joints (default ``"cmd_"``); None reads them as shape
        columns.

    Raises
    ------
    TrajectoryError
        A field of the wrong type, or a bad delimiter.
    UnknownOptionError
        From :meth:`from_dict`, for a name that is not a field.

    Examples
    --------
    >>> cols = CsvColumns(time="time", cost="power", delimiter=";")
    >>> CsvColumns.from_dict(cols.to_dict()) == cols
    True
    """

    time: str = "t"
    x: str = "x"
    y: str = "y"
    theta: str = "theta"
    shape: tuple[str, ...] | None = None
    cost: str | bool | None = None
    delimiter: str = ","
    pose: tuple[str, ...] | None = None
    commanded_prefix: str | None = COMMANDED_PREFIX

    def __post_init__(self) -> None:
        for field in ("time", "x", "y", "theta"):
            value = getattr(self, field)
            if not isinstance(value, str):
                raise TrajectoryError(f"CsvColumns: {field} must be a column name (a string), got {value!r}")
        object.__setattr__(self, "shape", _names(self.shape, "shape", True))
        object.__setattr__(self, "pose", _names(self.pose, "pose", True))
        if not (self.cost is None or self.cost is False or isinstance(self.cost, str)):
            raise TrajectoryError(f"CsvColumns: cost must be a column name, None (a column named cost if there is "
                                  f"one) or False (no cost column), got {self.cost!r}")
        d = self.delimiter
        if not isinstance(d, str) or len(d) != 1 or d in '"\r\n':
            raise TrajectoryError(
                f"CsvColumns: delimiter must be one character other than a quote or a line break, "
                f"got {d!r}; pass e.g. delimiter=',' or ';'"
            )
        if self.commanded_prefix is not None and (not isinstance(self.commanded_prefix, str)
                                                  or not self.commanded_prefix):
            raise TrajectoryError(f"CsvColumns: commanded_prefix must be a non-empty string or None, got "
                                  f"{self.commanded_prefix!r}")

    @classmethod
    def resolve(cls, columns: "CsvColumns | dict | None", where: str, keywords: dict[str, Any]) -> "CsvColumns":
        """The options of a reader: ``columns`` (a bag or its dict), else the reader's column ``keywords``.

        Parameters
        ----------
        columns : CsvColumns, dict or None
            The options as one object; None: build them from ``keywords``.
        where : str
            The reader, for messages.
        keywords : dict
            The reader's column keywords (field names of this class) and their values.

        Returns
        -------
        CsvColumns

        Raises
        ------
        TrajectoryError
            Invalid options (the message starts with ``where``), or
            ``columns`` together with column keywords that differ from their
            defaults.
        UnknownOptionError
            A dict with a name that is not a field.
        """
        try:
            if columns is None:
                return cls(**keywords)
            if isinstance(columns, dict):
                columns = cls.from_dict(columns)
            if not isinstance(columns, cls):
                raise TrajectoryError(f"columns must be a CsvColumns or its dict, got {type(columns).__name__}")
        except TrajectoryError as exc:
            raise TrajectoryError(f"{where}: {exc}") from None
        defaults = {f.name: f.default for f in dataclasses.fields(cls)}
        given = [k for k, v in keywords.items() if not (v is defaults[k] or (isinstance(v, str) and v == defaults[k]))]
        if given:
            raise TrajectoryError(f"{where}: pass the columns either as columns=CsvColumns(...) or as keywords, "
                                  f"not both (also given: {given})")
        return columns


# --------------------------------------------------------------------------
# the columns of a trajectory CSV
# --------------------------------------------------------------------------

def _role_columns(header: list[str], index: dict[str, int], columns: CsvColumns,
                  pose_roles: dict[str, str], where: str) -> dict[str, str]:
    """Role (time, pose components, cost, interpolated) -> the column as the file spells it."""
    roles = {"time": columns.time, **pose_roles}
    if columns.cost is None:
        # a column named cost (after normalisation) is the cost rate, never a joint
        if _column_key("cost") in index:
            roles["cost"] = header[index[_column_key("cost")]]
    elif columns.cost is not False:
        roles["cost"] = columns.cost
    if _column_key(INTERPOLATED_COLUMN) in index:  # the gap flag of geogait.data.recording, never a joint
        roles["interpolated"] = header[index[_column_key(INTERPOLATED_COLUMN)]]
    for role, name in roles.items():
        _require_column(name, role, index, header, columns.delimiter, where)
    # from here on every role names the column as it is spelled in the file
    roles = {role: header[index[_column_key(name)]] for role, name in roles.items()}
    named = list(roles.values())
    clash = sorted({n for n in named if named.count(n) > 1})
    if clash:
        raise TrajectoryError(
            f"{where}: column(s) {clash} are used for more than one of "
            f"time/{'/'.join(pose_roles)}/cost; give each its own column"
        )
    return roles


def _shape_columns(header: list[str], index: dict[str, int], columns: CsvColumns, roles: dict[str, str],
                   pose_roles: dict[str, str], where: str) -> tuple[list[str], dict[str, str], list[str]]:
    """The shape columns, commanded column by shape key, and the commanded columns in shape order."""
    named = list(roles.values())
    cost = roles.get("cost")
    prefix = columns.commanded_prefix
    prefix_key = _column_key(prefix) if prefix else ""

    def is_cmd(name: str) -> bool:
        return bool(prefix_key) and _column_key(name).startswith(prefix_key) \
            and name not in named

    def cmd_target(name: str) -> str:
        return _column_key(name)[len(prefix_key):]

    if columns.shape is None:
        shape_cols = [n for n in header if n not in named and not is_cmd(n)]
        if not shape_cols:
            raise TrajectoryError(
                f"{where}: no shape columns: every column of {header} is used for "
                f"time, pose, cost or commanded set-points; add shape columns to the file"
            )
        shape_keys = [_column_key(n) for n in shape_cols]
        stray = [n for n in header if is_cmd(n) and cmd_target(n) not in shape_keys]
        if stray:
            raise TrajectoryError(
                f"{where}: commanded column(s) {stray} name no shape column (expected "
                f"{prefix}<shape column>, shape columns are {shape_cols}); "
                f"rename them, pass shape=[...], or commanded_prefix=None to read them "
                f"as shape columns"
            )
        if cost is not None and _column_key("cost") in shape_keys:
            raise TrajectoryError(
                f"{where}: cost={cost!r} is the cost rate, and the column "
                f"{shape_cols[shape_keys.index(_column_key('cost'))]!r} would be read as a "
                f"joint angle; pass shape=[<joint columns>] to say which columns are joints"
            )
    else:
        shape_cols = list(columns.shape)
        if not shape_cols:
            raise TrajectoryError(f"{where}: shape=[] selects no shape columns; "
                                  f"name at least one, or pass shape=None")
        for name in shape_cols:
            _require_column(name, "shape", index, header, columns.delimiter, where)
        shape_cols = [header[index[_column_key(n)]] for n in shape_cols]
        bad = sorted({n for n in shape_cols if n in named or shape_cols.count(n) > 1})
        if bad:
            raise TrajectoryError(
                f"{where}: shape column(s) {bad} are listed twice or also used for "
                f"time/{'/'.join(pose_roles)}/cost; list each shape column once"
            )
    cmd_of: dict[str, str] = {}
    if prefix_key:
        for n in header:
            if is_cmd(n) and n not in shape_cols:
                cmd_of.setdefault(cmd_target(n), n)
    cmd_cols = [cmd_of[_column_key(n)] for n in shape_cols if _column_key(n) in cmd_of]
    return shape_cols, cmd_of, cmd_cols


def _checked_values(rows: list[list[str]], lines: list[int], cols: list[int], header: list[str],
                    time: str, missing: bool, where: str) -> np.ndarray:
    """The selected columns as floats (time first), finite (``missing``: NaN allowed but in time), time increasing."""
    values = _parse_numbers(rows, lines, cols, header, where, empty_is_nan=missing)
    bad = ~np.isfinite(values) if not missing else np.isinf(values)
    if missing:  # NaN cells are missing samples (geogait.data.recording); the time column must be complete
        bad[:, 0] |= np.isnan(values[:, 0])
    if bad.any():
        i, j = (int(k) for k in np.argwhere(bad)[0])
        raise TrajectoryError(
            f"{where}: line {lines[i]}, column {header[cols[j]]!r} holds "
            f"{_describe_nonfinite(values[i, j])}; remove or interpolate missing "
            f"samples before building a Trajectory"
        )
    if values.shape[0] > 1:
        steps = np.flatnonzero(~(np.diff(values[:, 0]) > 0))
        if steps.size:
            k = int(steps[0]) + 1
            raise TrajectoryError(
                f"{where}: time column {time!r} is not strictly increasing at sample "
                f"{k} (line {lines[k]}: {float(values[k, 0])!r} after {float(values[k - 1, 0])!r} "
                f"on line {lines[k - 1]}); sort the rows by time and drop duplicated "
                f"time stamps"
            )
    return values


def read_trajectory_csv(path: str | os.PathLike, columns: CsvColumns, *, group: Any, missing: bool = False,
                        where: str | None = None) -> dict[str, Any]:
    """The arrays of a trajectory CSV, as :class:`~geogait.data.trajectory.Trajectory` keywords.

    :meth:`geogait.data.trajectory.Trajectory.from_csv` documents the format.

    Parameters
    ----------
    path : path-like
        The CSV file.
    columns : CsvColumns
        Which column holds what.
    group : LieGroup, str or dict
        The group of the poses (decides the pose columns).
    missing : bool
        True keeps empty-but-numeric NaN cells (missing samples, for
        :mod:`geogait.data.recording`) instead of refusing them; inf is
        refused either way, and the time column must be complete.
    where : str, optional
        What is reading, for messages (default ``read_trajectory_csv(path)``).

    Returns
    -------
    dict
        ``t``, ``r``, ``g``, ``cost_rate``, ``group``, ``commanded``,
        ``actuated``, ``interpolated`` (Trajectory keywords) and
        ``shape_names`` (the shape columns as the file spells them).

    Raises
    ------
    TrajectoryError
        A malformed file, a missing, ambiguous or doubly used column, a
        non-numeric or non-finite value, time stamps that do not increase,
        or a group without a column form (SE(3)).
    """
    where = f"read_trajectory_csv({os.fspath(path)!r})" if where is None else where
    grp = _resolve_group(group, where)
    pose_roles = _csv_pose_columns(grp, columns.x, columns.y, columns.theta, columns.pose, where)
    header, rows, lines = read_csv_rows(path, columns.delimiter, where)
    if header is None:
        raise TrajectoryError(
            f"{where}: the file is empty; expected a header line naming the "
            f"columns, such as t,{','.join(grp.pose_names)},r0"
        )
    index = _header_index(header, where)
    roles = _role_columns(header, index, columns, pose_roles, where)
    shape_cols, cmd_of, cmd_cols = _shape_columns(header, index, columns, roles, pose_roles, where)
    cost, flag = roles.get("cost"), roles.get("interpolated")
    pose_cols = [roles[role] for role in pose_roles]
    used = ([roles["time"], *pose_cols, *shape_cols] + ([cost] if cost is not None else [])
            + cmd_cols + ([flag] if flag is not None else []))
    cols = [index[_column_key(name)] for name in used]
    values = _checked_values(rows, lines, cols, header, roles["time"], missing, where)
    p, n, c = len(pose_cols), len(shape_cols), int(cost is not None)
    interpolated = None
    if flag is not None:
        interpolated, values = values[:, -1], values[:, :-1]
        if not np.isin(interpolated, (0.0, 1.0)).all():
            i = int(np.flatnonzero(~np.isin(interpolated, (0.0, 1.0)))[0])
            raise TrajectoryError(f"{where}: line {lines[i]}, column {flag!r} holds {interpolated[i]!r}; "
                                  "the interpolated flag must be 0 (measured) or 1 (filled in)")
        interpolated = interpolated.astype(bool)
    actuated = commanded = None
    if cmd_cols:
        actuated = np.array([_column_key(name) in cmd_of for name in shape_cols])
        commanded = values[:, 1 + p + n + c:]
    return {"t": values[:, 0], "r": values[:, 1 + p:1 + p + n], "g": values[:, 1:1 + p],
            "cost_rate": values[:, 1 + p + n] if cost is not None else None, "group": grp,
            "commanded": commanded, "actuated": actuated, "interpolated": interpolated,
            "shape_names": tuple(shape_cols)}


def write_trajectory_csv(traj: Any, path: str | os.PathLike, *, shape_names: Sequence[str] | None = None,
                         delimiter: str = ",") -> None:
    """Write ``traj`` as a CSV (:meth:`geogait.data.trajectory.Trajectory.to_csv` documents the format).

    Parameters
    ----------
    traj : Trajectory
        The trial.
    path : path-like
        Written atomically (an interrupted write leaves any old file intact).
    shape_names : sequence of str, optional
        The shape columns' names (default ``r0, r1, ...``).
    delimiter : str
        The field delimiter.

    Raises
    ------
    TrajectoryError
        A group without a column form (SE(3)), or invalid ``shape_names``.
    """
    if traj.group.pose_names is None:
        raise TrajectoryError(
            f"Trajectory.to_csv: {traj.group.name} poses of shape "
            f"{traj.group.pose_shape} have no CSV column form; use "
            f"Trajectory.save_npz (and Trajectory.load_npz) instead"
        )
    pose_names = list(traj.group.pose_names)
    reserved = ["t", *pose_names, "cost", INTERPOLATED_COLUMN]
    if shape_names is None:
        names = [f"r{i}" for i in range(traj.shape_dim)]
    else:
        names = [shape_names] if isinstance(shape_names, str) else list(shape_names)
        if len(names) != traj.shape_dim:
            raise TrajectoryError(
                f"Trajectory.to_csv: shape_names has {len(names)} names for "
                f"{traj.shape_dim} shape variables; give one name per column of r"
            )
        bad = sorted({str(n) for n in names
                      if not isinstance(n, str) or not n.strip() or n in reserved
                      or names.count(n) > 1 or n.startswith(COMMANDED_PREFIX)})
        if bad:
            raise TrajectoryError(
                f"Trajectory.to_csv: invalid shape_names {bad}: names must be "
                f"non-empty, unique strings other than {reserved} and not starting "
                f"with {COMMANDED_PREFIX!r}"
            )
    header = ["t", *pose_names, *names]
    blocks = [traj.t[:, None], traj.g, traj.r]
    if traj.cost_rate is not None:
        header.append("cost")
        blocks.append(traj.cost_rate[:, None])
    if traj.commanded is not None:
        header.extend(COMMANDED_PREFIX + names[j]
                      for j in np.flatnonzero(traj.actuated_mask))
        blocks.append(traj.commanded)
    if traj.interpolated is not None:
        header.append(INTERPOLATED_COLUMN)
        blocks.append(traj.interpolated[:, None].astype(int))
    data = np.hstack(blocks).tolist()
    with atomic_writer(path, "w", newline="") as fh:
        writer = csv.writer(fh, delimiter=delimiter, lineterminator="\n")
        writer.writerow(header)
        writer.writerows([repr(v) for v in row] for row in data)
