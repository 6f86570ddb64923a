"""The tire-measurement format: documented columns, validation with clear errors, a usage report.

One row per sample, SI units, header names exactly (see ``docs/diagnosis.md``)::

    test,tire,snow,snow_depth_m,vx_mps,Fz_N,slip_ratio,slip_angle_deg,Fx_N,Fy_N

``test`` is ``longitudinal`` (the measured force compared with a model is ``Fx_N``), ``lateral``
(``Fy_N``) or ``combined`` (slip ratio swept at a held slip angle, or the reverse: ``Fx_N`` and
``Fy_N`` are both compared; in memory each combined row is two samples, see :data:`COMPARED_COLUMN`). ``slip_ratio`` is the practical slip of thesis Eq. (4.3) (< 0 braking, > 0 driving),
``slip_angle_deg`` the slip angle of Eq. (4.4) in degrees (the only non-SI column, named so).
Extra columns are kept (numeric ones can be used as variables by the residual analysis); a column
``sweep`` (any label) overrides the automatic sweep detection.

Validation never drops a row silently. File-level problems (missing or misspelt columns, unknown
test/tire/snow values, slip angles that look like radians) always raise. Row-level problems
(non-numeric or NaN values, loads <= 0, slips outside their range, negative speeds) raise a
:class:`MeasurementError` that lists the rows, unless ``exclude_invalid=True``: then those rows are
excluded and :class:`ValidationReport` says how many and why. Exact duplicate rows (every column
equal to an earlier row) are excluded and reported unless ``keep_duplicates=True``.

Files in another sign convention (``convention="sae"``, ``"iso"``, ``"adapted-iso"``) are
converted to vehsim's first (:mod:`vehsim.measurements.conventions`, every conversion listed in
the report); a file that looks mirrored for the chosen convention raises a one-line error naming
the convention to pass (``check_convention=False`` switches that off).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from ..snow import SNOW_TYPES, get_snow
from ..tires.params import TIRE_TYPES
from .column_names import match_columns
from .conventions import check_tire_convention, check_tire_loads, tire_to_vehsim
from .helpers import MeasurementError  # noqa: F401 - re-exported, vehsim.measurements.MeasurementError
from .helpers import level_ids as _level_ids, parse_numeric as _parse_numeric
from .helpers import rows_text as _rows_text, suggest as _suggest

__all__ = [
    "COLUMNS", "REQUIRED_COLUMNS", "NUMERIC_COLUMNS", "TEST_TYPES", "COMPARED_COLUMN", "MeasurementError",
    "ValidationReport", "TireMeasurements", "validate_columns", "duplicate_rows",
]

#: Required columns: name -> (unit, meaning). Units are stored as HDF5 ``unit`` attributes.
COLUMNS: dict[str, tuple[str, str]] = {
    "test": ("", "'longitudinal' (Fx_N is compared), 'lateral' (Fy_N is compared) or 'combined' (both)"),
    "tire": ("", "tire type of Tables 5.1/5.2: " + ", ".join(TIRE_TYPES)),
    "snow": ("", "snow type: " + ", ".join(SNOW_TYPES)),
    "snow_depth_m": ("m", "depth of the loose snow layer, >= 0, within the plate-loading data"),
    "vx_mps": ("m/s", "forward speed of the wheel centre, >= 0"),
    "Fz_N": ("N", "vertical load, > 0"),
    "slip_ratio": ("1", "practical slip, thesis Eq. (4.3): < 0 braking, > 0 driving, in [-1, 1]"),
    "slip_angle_deg": ("deg", "slip angle arctan(vy/vx), thesis Eq. (4.4), degrees, |.| < 90"),
    "Fx_N": ("N", "measured longitudinal force on the tire (ISO 8855 wheel axes)"),
    "Fy_N": ("N", "measured lateral force on the tire (ISO 8855 wheel axes)"),
}
#: Columns every tire-measurement file must have, in the documented order.
REQUIRED_COLUMNS = tuple(COLUMNS)
TEXT_COLUMNS = ("test", "tire", "snow")
#: Required columns holding numbers (all but ``test``, ``tire``, ``snow``).
NUMERIC_COLUMNS = tuple(c for c in REQUIRED_COLUMNS if c not in TEXT_COLUMNS)
#: Values of the ``test`` column: a slip-ratio sweep, a slip-angle sweep, or a combined-slip sweep.
TEST_TYPES = ("longitudinal", "lateral", "combined")
#: In-memory column saying which force a sample compares (``"Fx"`` or ``"Fy"``), present when the
#: data hold combined rows: :func:`validate_columns` turns each combined row into two samples, one per force, so
#: that every consumer (fit, residuals, diagnosis) sees one compared force per sample;
#: :func:`vehsim.measurements.write_measurements` writes the row once again.
COMPARED_COLUMN = "compared"

#: A lateral test whose largest |slip_angle_deg| is below this is taken for radians [deg]: a
#: lateral sweep spans several degrees, and 0.6 rad = 34 deg is a large sweep in radians.
RADIAN_SUSPICION_DEG = 0.6


@dataclass(frozen=True)
class ValidationReport:
    """What validation did with the rows of a measurement file.

    Parameters
    ----------
    source : str
        File name (or ``"<memory>"``).
    n_rows : int
        Data rows read.
    excluded : mapping
        Reason -> row numbers (1-based data rows, i.e. file line minus the header) excluded.
    notes : tuple of str
        Anything worth knowing that did not exclude rows (e.g. an unused empty force column).
    conversions : tuple of str
        Every sign, slip or unit conversion applied to the file's columns (``--convention``).
    """

    source: str
    n_rows: int
    excluded: Mapping[str, tuple[int, ...]] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    conversions: tuple[str, ...] = ()

    @property
    def n_excluded(self) -> int:
        return len({r for rows in self.excluded.values() for r in rows})

    @property
    def n_used(self) -> int:
        return self.n_rows - self.n_excluded

    def to_dict(self) -> dict:
        return {"source": self.source, "rows_read": self.n_rows, "rows_used": self.n_used,
                "rows_excluded": self.n_excluded,
                "excluded": {k: list(v) for k, v in self.excluded.items()}, "notes": list(self.notes),
                "conversions": list(self.conversions)}

    def __str__(self) -> str:
        lines = [f"{self.source}: {self.n_used} of {self.n_rows} rows used"]
        for reason, rows in self.excluded.items():
            lines.append(f"  excluded {len(rows)} row(s), {reason}: rows {_rows_text(rows)}")
        lines += [f"  converted: {c}" for c in self.conversions]
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)


def _factorize(values) -> tuple[np.ndarray, np.ndarray]:
    """``(levels, codes)`` of a 1-D array, ``levels`` sorted as by :func:`numpy.unique` and
    ``levels[codes] == values``. Text columns with few distinct values (test, tire, snow) are coded
    by one comparison per value instead of a sort of every string."""
    values = np.asarray(values)
    if values.dtype.kind in "US" and values.size:
        codes = np.full(values.size, -1)
        found = []
        while len(found) < 32:
            todo = np.flatnonzero(codes < 0)
            if todo.size == 0:
                levels = np.array(found, dtype=values.dtype)
                order = np.argsort(levels, kind="stable")
                rank = np.empty(order.size, dtype=int)
                rank[order] = np.arange(order.size)
                return levels[order], rank[codes]
            level = values[todo[0]]
            codes[values == level] = len(found)
            found.append(level)
    levels, codes = np.unique(values, return_inverse=True)
    return levels, codes.ravel()


def _group_codes(parts) -> tuple[np.ndarray, list]:
    """One integer per row for the combination of ``parts`` (rows equal in every part share it),
    numbered in the order of first appearance, and the ``levels`` of each part."""
    key = np.zeros(len(parts[0]), dtype=np.int64)
    all_levels = []
    for part in parts:
        levels, codes = _factorize(part)
        if int(key.max(initial=0)) >= 2**62 // max(len(levels), 1):
            key = np.unique(key, return_inverse=True)[1].ravel().astype(np.int64)   # compact first
        key = key * len(levels) + codes
        all_levels.append(levels)
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty(order.size, dtype=int)
    rank[order] = np.arange(order.size)
    return rank[inverse.ravel()], all_levels


@dataclass(frozen=True, eq=False)
class TireMeasurements:
    """Validated tire-rig measurements, one entry per sample (see module docstring for the format).

    Build with :func:`validate_columns` or :func:`vehsim.measurements.read_measurements`.

    Parameters
    ----------
    columns : mapping
        Column name -> ndarray (numeric columns float, text columns str), all the same length;
        the required columns plus any extra ones.
    report : ValidationReport
        How many rows were read, used and excluded, and why.
    meta : mapping
        Free-form description (e.g. the truth of a synthetic data set).
    """

    columns: Mapping[str, np.ndarray]
    report: ValidationReport
    meta: Mapping = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.columns["Fz_N"])

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.columns[name]
        except KeyError:
            raise KeyError(f"no column {name!r}{_suggest(str(name), list(self.columns))}; "
                           f"columns are {list(self.columns)}") from None

    def __contains__(self, name) -> bool:
        return name in self.columns

    def __iter__(self):
        """The column names (as a pandas DataFrame: ``len`` counts rows, iteration and ``in`` columns)."""
        return iter(self.columns)

    @property
    def extra_columns(self) -> tuple[str, ...]:
        return tuple(c for c in self.columns if c not in REQUIRED_COLUMNS)

    @property
    def slip_angle(self) -> np.ndarray:
        """Slip angle [rad] (the file holds degrees)."""
        return np.deg2rad(self.columns["slip_angle_deg"])

    @property
    def longitudinal(self) -> np.ndarray:
        """True where ``Fx_N`` is compared (longitudinal tests and the Fx sample of a combined row),
        False where ``Fy_N`` is (lateral tests and the Fy sample of a combined row)."""
        test = self.columns["test"]
        fx = test == "longitudinal"
        if COMPARED_COLUMN in self.columns:
            fx = fx | ((test == "combined") & (self.columns[COMPARED_COLUMN] == "Fx"))
        return fx

    @property
    def combined(self) -> np.ndarray:
        """True for the samples of combined-slip rows (both ``Fx_N`` and ``Fy_N`` compared)."""
        return self.columns["test"] == "combined"

    @property
    def measured_force(self) -> np.ndarray:
        """The compared force per sample [N]: ``Fx_N`` where :attr:`longitudinal`, else ``Fy_N``."""
        return np.where(self.longitudinal, self.columns["Fx_N"], self.columns["Fy_N"])

    def _cached(self, name, compute):
        """``compute()`` once per data set (the columns are not changed after validation)."""
        cache = self.__dict__.setdefault("_cache", {})
        if name not in cache:
            cache[name] = compute()
        return cache[name]

    def conditions(self) -> list[tuple[tuple[str, str, float], np.ndarray]]:
        """Groups sharing a tire type, snow type and snow depth: ``[((tire, snow, depth_m), rows)]``."""
        return [(k, rows.copy()) for k, rows in self._cached("conditions", self._conditions)]

    def _conditions(self):
        c = self.columns
        parts = [c["tire"], c["snow"], np.round(c["snow_depth_m"], 6)]
        group, _ = _group_codes(parts)            # numbered in order of first appearance
        order = np.argsort(group, kind="stable")
        starts = np.flatnonzero(np.diff(group[order], prepend=-1))
        out = []
        for rows in np.split(order, starts[1:]):
            i = rows[0]
            out.append(((str(c["tire"][i]), str(c["snow"][i]), float(parts[2][i])), rows.astype(int)))
        return out

    def load_levels(self) -> np.ndarray:
        """Nominal-load level of each sample (loads within 5 % of each other share a level)."""
        return _level_ids(self.columns["Fz_N"])

    def speed_levels(self) -> np.ndarray:
        """Nominal-speed level of each sample (speeds within 5 % share a level)."""
        return _level_ids(self.columns["vx_mps"], abs_gap=0.05)

    def sweep_ids(self) -> np.ndarray:
        """Sweep of each sample, 0 ... n_sweeps-1.

        From the ``sweep`` column if there is one (together with ``test``); otherwise a sweep is a
        run of consecutive rows with the same test, tire, snow, depth, load level and speed level.
        """
        return self._cached("sweep_ids", self._sweep_ids).copy()

    def _sweep_ids(self):
        c = self.columns
        parts = [c["test"], c["tire"], c["snow"], np.round(c["snow_depth_m"], 6)]
        if COMPARED_COLUMN in c:                 # the Fx and Fy samples of a combined sweep are two sweeps
            parts.append(c[COMPARED_COLUMN])
        if "sweep" in c:
            parts.append(np.asarray(c["sweep"]))
        else:
            parts += [self.load_levels(), self.speed_levels()]
        group, levels = _group_codes(parts)
        if "sweep" in c:
            # number the sweeps in the order of their text keys "test|tire|snow|depth|sweep", as
            # np.unique of the joined strings did; only one string per distinct sweep is built
            first = np.unique(group, return_index=True)[1]
            text = [[str(x) for x in np.asarray(p)[first].astype(str).tolist()] for p in parts]
            keys = np.array(["|".join(t) for t in zip(*text)])
            _, ids = np.unique(keys, return_inverse=True)
            return ids.ravel()[group]
        change = np.concatenate([[True], group[1:] != group[:-1]])
        return np.cumsum(change) - 1

    def subset(self, rows) -> "TireMeasurements":
        """The samples at ``rows`` (integer indices or a boolean mask), same report and meta."""
        rows = np.asarray(rows)
        return TireMeasurements({k: v[rows] for k, v in self.columns.items()}, self.report, self.meta)

    def select(self, **equal) -> "TireMeasurements":
        """Samples whose columns equal the given values, e.g. ``select(tire="nordic", test="lateral")``."""
        mask = np.ones(len(self), dtype=bool)
        for name, value in equal.items():
            column = self[name]
            mask &= column == (value if column.dtype.kind in "US" else float(value))
        if not mask.any():
            raise MeasurementError(f"no samples with {equal}")
        return self.subset(mask)


def _text(values) -> np.ndarray:
    arr = np.asarray(values)
    if arr.dtype.kind == "S" or arr.dtype == object:
        arr = np.array([v.decode() if isinstance(v, bytes) else str(v) for v in arr.tolist()], dtype=str)
    return np.char.strip(arr.astype(str))


def _check_categories(name, values, allowed, errors):
    known = np.zeros(values.shape, dtype=bool)
    for a in allowed:
        known |= values == a
    unknown = sorted(set(values[~known].tolist()))
    for u in unknown:
        rows = np.flatnonzero(values == u) + 1
        errors.append(f"column {name!r} has unknown value {u!r}{_suggest(u, allowed)} in rows "
                      f"{_rows_text(rows)}; allowed: {', '.join(allowed)}")


#: Reason under which exact duplicate rows are excluded (see ``keep_duplicates``).
DUPLICATE_REASON = ("exact duplicate of an earlier row (dropped: repeated rows shrink the standard errors by "
                    "sqrt(2); keep them with keep_duplicates=True, CLI --keep-duplicates)")


def _column_codes(values) -> np.ndarray:
    """Integer code of each entry of a column: equal entries, equal codes (text compared stripped)."""
    arr = np.asarray(values)
    if arr.dtype.kind not in "fiub":
        arr = np.char.strip(arr.astype(str))
    return np.unique(arr, return_inverse=True)[1].ravel().astype(np.int64)


def duplicate_rows(raw: Mapping[str, Sequence]) -> np.ndarray:
    """Mask of rows whose every column equals that of an earlier row (the first one is not marked).

    Each column is coded to integers, the codes of a row are hashed to 64 bits, and a row is a
    duplicate when it shares its hash with an earlier row *and* all its codes with that row
    (so a hash collision never drops a row). O(n log n): 10^6 rows x 11 columns in about 2 s.
    """
    codes = np.stack([_column_codes(v) for v in raw.values()], axis=1)
    h = np.zeros(len(codes), dtype=np.uint64)
    with np.errstate(over="ignore"):
        for j in range(codes.shape[1]):
            h = h * np.uint64(1_000_003) + codes[:, j].astype(np.uint64) + np.uint64(0x9E3779B97F4A7C15)
    _, first, group = np.unique(h, return_index=True, return_inverse=True)
    representative = first[group.ravel()]
    return (representative != np.arange(len(codes))) & np.all(codes == codes[representative], axis=1)


def validate_columns(raw: Mapping[str, Sequence], source: str = "<memory>", *,
                     exclude_invalid: bool = False, check_angle_unit: bool = True,
                     meta: Mapping | None = None, convention: str = "vehsim", check_convention: bool = True,
                     keep_duplicates: bool = False) -> TireMeasurements:
    """Check raw columns against the documented format and build :class:`TireMeasurements`.

    Parameters
    ----------
    raw : mapping
        Column name -> sequence of values (strings as read from a CSV, or arrays).
    source : str
        Name used in messages.
    exclude_invalid : bool
        Exclude rows with non-numeric/NaN values, loads <= 0, slips out of range or negative speeds
        (reported in :attr:`TireMeasurements.report`) instead of raising.
    check_angle_unit : bool
        Raise if a lateral test's slip angles all lie within +-0.6, which means radians were written
        into the degrees column. Switch off only for genuinely tiny-angle sweeps.
    meta : mapping, optional
        Stored as :attr:`TireMeasurements.meta`.
    convention : {"vehsim", "sae", "iso", "adapted-iso"}
        Sign convention of the file (:mod:`vehsim.measurements.conventions`); the columns are
        converted to vehsim's first and every conversion is listed in the report.
    check_convention : bool
        After conversion, raise a one-line error when the data look mirrored: loads mostly <= 0,
        ``dFy/dalpha > 0`` in lateral tests or ``dFx/ds < 0`` in longitudinal tests near zero slip.
        Switch off only for genuinely odd data.
    keep_duplicates : bool
        Keep exact duplicate rows (every column equal to an earlier row); by default they are
        excluded and reported, since they shrink the fit's standard errors by sqrt(2).

    Raises
    ------
    MeasurementError
        Listing every problem found, each with the rows concerned and how to fix it.
    """
    header = [str(h).strip() for h in raw]
    raw = match_columns(raw, COLUMNS, source)      # fx_n is Fx_N (column_names)
    missing = [c for c in REQUIRED_COLUMNS if c not in raw]
    if missing:
        unknown = [h for h in header if h not in REQUIRED_COLUMNS]
        separator = next((sep for sep in (";", "\t", "|") if len(header) <= 2 and any(sep in h for h in header)), None)
        if separator is not None:
            shown = {";": "';'", "\t": "tabs", "|": "'|'"}[separator]
            raise MeasurementError(
                f"{source}: the header is one column separated by {shown}, but vehsim's measurement files are "
                f"comma-separated; convert the file, or read it with vehsim import and a profile that sets "
                f"delimiter (docs/import.md)")
        parts = [f"{m!r}{_suggest(m, unknown)}" for m in missing]
        raise MeasurementError(
            f"{source}: missing column(s) {', '.join(parts)}. The header must contain exactly "
            f"{','.join(REQUIRED_COLUMNS)} (extra columns are kept); found {','.join(header)}")
    lengths = {k: len(v) for k, v in raw.items()}
    if len(set(lengths.values())) != 1:
        raise MeasurementError(f"{source}: columns have different lengths {lengths}")
    n = lengths["Fz_N"]
    if n == 0:
        raise MeasurementError(f"{source}: no data rows")
    duplicate = duplicate_rows(raw)
    file_raw = raw
    raw, conversions = tire_to_vehsim(raw, convention)

    errors: list[str] = []
    notes: list[str] = []
    if duplicate.any() and keep_duplicates:
        notes.append(f"{int(duplicate.sum())} row(s) are exact duplicates of earlier rows, kept "
                     f"(keep_duplicates=True): rows {_rows_text(np.flatnonzero(duplicate) + 1)}")
    cols: dict[str, np.ndarray] = {}
    for name in TEXT_COLUMNS:
        cols[name] = _text(raw[name])
    _check_categories("test", cols["test"], TEST_TYPES, errors)
    _check_categories("tire", cols["tire"], TIRE_TYPES, errors)
    _check_categories("snow", cols["snow"], SNOW_TYPES, errors)
    if errors:
        raise MeasurementError(f"{source}:\n  " + "\n  ".join(errors))

    if COMPARED_COLUMN in raw:
        raise MeasurementError(f"{source}: column {COMPARED_COLUMN!r} is reserved (vehsim marks the Fx and Fy samples "
                               f"of combined-slip rows with it); rename it")
    longitudinal = cols["test"] == "longitudinal"
    combined = cols["test"] == "combined"
    row_problems: dict[str, np.ndarray] = {}
    for name in NUMERIC_COLUMNS:
        values, bad = _parse_numeric(raw[name])
        cols[name] = values
        not_finite = bad | ~np.isfinite(values)
        if name in ("Fx_N", "Fy_N"):
            used = (longitudinal if name == "Fx_N" else ~longitudinal & ~combined) | combined
            unused_missing = not_finite & ~used
            if unused_missing.any():
                notes.append(f"{name} is empty or not a number in {int(unused_missing.sum())} "
                             f"{'lateral' if name == 'Fx_N' else 'longitudinal'} row(s), where it is not compared")
                cols[name] = np.where(unused_missing, np.nan, values)
            not_finite &= used
        if not_finite.any():
            row_problems[f"{name} is not a finite number"] = not_finite

    if check_convention:
        lateral_rows = ~longitudinal & ~combined
        check_tire_loads(cols["Fz_N"], tuple(_parse_numeric(file_raw[k])[0][lateral_rows] for k in
                                             ("slip_angle_deg", "Fy_N", "Fz_N")), convention, source)

    c = cols
    with np.errstate(invalid="ignore"):
        checks = {
            "Fz_N <= 0 (a rig sample needs a load)": c["Fz_N"] <= 0,
            "vx_mps < 0 (the snow models are for forward travel)": c["vx_mps"] < 0,
            "|slip_ratio| > 1 (Eq. 4.3 bounds it to [-1, 1]; an SAE/ISO slip ratio kappa exceeds 1 in traction: "
            "pass --convention sae or iso)": np.abs(c["slip_ratio"]) > 1,
            "|slip_angle_deg| >= 90": np.abs(c["slip_angle_deg"]) >= 90,
            "snow_depth_m < 0": c["snow_depth_m"] < 0,
        }
    row_problems.update({k: v for k, v in checks.items() if v.any()})

    # file-level unit checks, on the rows that are otherwise fine
    ok = ~np.any(list(row_problems.values()), axis=0) if row_problems else np.ones(n, dtype=bool)
    depth = c["snow_depth_m"][ok]
    if depth.size and np.nanmax(depth) > 0.5:
        errors.append(f"snow_depth_m goes up to {np.nanmax(depth):.4g}: that looks like millimetres or "
                      "centimetres; the column is in metres (25 mm -> 0.025)")
    else:
        for snow in np.unique(c["snow"][ok]):
            limit = get_snow(snow).max_tabulated_depth_m
            too_deep = ok & (c["snow"] == snow) & (c["snow_depth_m"] > limit + 1e-12)
            if too_deep.any():
                errors.append(f"snow_depth_m exceeds the {snow} plate-loading data ({limit * 1e3:.0f} mm, thesis "
                              f"Fig. 2.2) in rows {_rows_text(np.flatnonzero(too_deep) + 1)}")
    lateral_ok = ok & ~longitudinal & ~combined
    if check_angle_unit and lateral_ok.any():
        largest = float(np.max(np.abs(c["slip_angle_deg"][lateral_ok])))
        if 0 < largest < RADIAN_SUSPICION_DEG:
            errors.append(
                f"slip_angle_deg of the lateral tests stays within +-{largest:.3g}: that looks like radians "
                f"written into the degrees column (a lateral sweep spans several degrees); multiply by "
                f"180/pi, or pass check_angle_unit=False (CLI: --no-angle-check) for a tiny-angle sweep")
    if errors:
        raise MeasurementError(f"{source}:\n  " + "\n  ".join(errors))

    for name, values in raw.items():
        if name in COLUMNS:
            continue
        numeric, bad = _parse_numeric(values)
        cols[name] = numeric if not bad.any() else _text(values)
    if not keep_duplicates:
        ok = ok & ~duplicate
    if check_convention and ok.any():    # signs before row problems: a mirrored file fails as such
        checked = {k: cols[k][ok] for k in (*REQUIRED_COLUMNS, "sweep") if k in cols}   # what the check reads
        checked["test"] = np.where(combined[ok], "longitudinal", checked["test"])   # dFx/ds > 0 in a combined sweep
        check_tire_convention(TireMeasurements(checked, ValidationReport(source, n)), convention, source)
        del checked

    if row_problems and not exclude_invalid:
        lines = [f"{reason}: rows {_rows_text(np.flatnonzero(mask) + 1)}" for reason, mask in row_problems.items()]
        raise MeasurementError(
            f"{source}: invalid rows (data rows numbered from 1 after the header):\n  " + "\n  ".join(lines)
            + "\nFix them, or exclude them with exclude_invalid=True (CLI: --exclude-invalid); "
              "the report then lists every excluded row")
    excluded = {reason: tuple(int(i) for i in np.flatnonzero(mask) + 1) for reason, mask in row_problems.items()}
    if duplicate.any() and not keep_duplicates:
        excluded[DUPLICATE_REASON] = tuple(int(i) for i in np.flatnonzero(duplicate) + 1)
    if not ok.any():
        raise MeasurementError(f"{source}: every row is invalid:\n  " + "\n  ".join(excluded))

    del c, raw, file_raw
    cols = _two_samples_per_combined_row(cols, np.flatnonzero(ok), notes)
    report = ValidationReport(source, n, excluded, tuple(notes), conversions)
    data = TireMeasurements(cols, report, dict(meta or {}))
    return data


def _two_samples_per_combined_row(cols: dict, rows: np.ndarray, notes: list) -> dict:
    """The rows ``rows`` of ``cols`` (new arrays, column by column: ``cols`` is emptied as they are
    made, so a large file is not held twice), each combined-slip row as two samples, its Fx sample
    in place and its Fy sample appended after all rows (in file order); :data:`COMPARED_COLUMN`
    says the compared force of every sample."""
    test = cols["test"][rows]
    combined = test == "combined"
    index = np.concatenate([rows, rows[combined]]) if combined.any() else rows
    out = {k: cols.pop(k)[index] for k in list(cols)}
    if not combined.any():
        return out
    mark = np.where(combined | (test == "longitudinal"), "Fx", "Fy")
    out[COMPARED_COLUMN] = np.concatenate([mark, np.full(int(combined.sum()), "Fy")]).astype(str)
    notes.append(f"{int(combined.sum())} combined-slip row(s) compare Fx_N and Fy_N: each is two samples")
    return out


def one_row_per_combined_sample(columns: Mapping[str, np.ndarray]) -> dict:
    """The columns as a file holds them: the Fy sample of each combined row dropped (it repeats the
    row of its Fx sample) and :data:`COMPARED_COLUMN` removed. Rows whose Fx sample is absent
    (a subset of Fy samples) are kept."""
    if COMPARED_COLUMN not in columns:
        return dict(columns)
    compared = np.asarray(columns[COMPARED_COLUMN])
    combined = np.asarray(columns["test"]) == "combined"
    fy_copy = combined & (compared == "Fy")
    keep = ~fy_copy if np.any(combined & (compared == "Fx")) else np.ones(compared.shape, dtype=bool)
    return {k: np.asarray(v)[keep] for k, v in columns.items() if k != COMPARED_COLUMN}
