"""Case bookkeeping and summary statistics shared by the calibration drivers
(``benchmarks/diagnosis_calibration.py`` for rig files, ``benchmarks/vehicle_calibration.py`` for
vehicle run sets): the source fingerprint, the resumable per-case JSON store with a progress file,
the verdict class of a diagnosis, the confusion counts, false positives on controls with their
one-sided 95 % Clopper-Pearson upper bound, the borderline rate, and the confusion-matrix panel of
the figures.

Like the generators of this folder it imports nothing from vehsim (``tests/test_calibration.py``
checks the folder): a diagnosis enters only as its ``to_dict()``, vehsim's sources only as files
to hash. A case is any object with a ``key`` (a file name) and a result any JSON-able dict with
``key``, ``fingerprint``, ``ensemble``, ``effect`` (None on controls), ``base`` and
``vehsim = {"class", "missing_effect", "verdict", ...}``.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import time
from pathlib import Path

import numpy as np

__all__ = ["fingerprint", "classify", "load_results", "store_result", "run_cases", "row_name", "confusion",
           "upper95", "binomial_se", "ensemble_summary", "is_borderline", "plot_confusion"]

HERE = Path(__file__).resolve().parent


def fingerprint(*driver_files) -> str:
    """Hash of vehsim's sources, of this folder's and of ``driver_files``: results of other code
    are recomputed (16 hex digits)."""
    spec = importlib.util.find_spec("vehsim")
    if spec is None or spec.origin is None:
        raise RuntimeError("vehsim is not importable: activate the venv and set PYTHONPATH to the worktree's src")
    h = hashlib.sha256()
    roots = [Path(spec.origin).resolve().parent, HERE]
    for p in sorted(p for r in roots for p in r.rglob("*.py")) + [Path(f).resolve() for f in driver_files]:
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def more_cells(text: str) -> list:
    """The cells of a driver's ``--more`` option, ``"E:EFFECT:STRENGTH,..."``, as ``(ensemble, effect,
    strength)`` tuples; a cell that does not have three fields is an error that names it."""
    cells = []
    for cell in filter(None, (c.strip() for c in text.split(","))):
        parts = cell.split(":")
        if len(parts) != 3:
            raise SystemExit(f"--more: {cell!r} is not ENSEMBLE:EFFECT:STRENGTH (e.g. A:snow_snow:0.25)")
        cells.append((parts[0], parts[1], float(parts[2])))
    return cells


def classify(d: dict) -> str:
    """Verdict class of a diagnosis ``d`` (its ``to_dict()``): the named effect, ``borderline``
    (the answer itself is borderline, not only a side decision such as a look-alike), ``partly``
    (a significant candidate that does not explain) or ``none``."""
    if d["missing_effect"]:
        return d["missing_effect"]
    if is_borderline(d):
        return "borderline"
    if any(c.get("significant") for c in d["candidates"]):
        return "partly"
    return "none"


def is_borderline(d: dict) -> bool:
    """The verdict sentence itself starts with "borderline" (``d`` a diagnosis or a result's ``vehsim``)."""
    return str(d.get("verdict", "")).lower().startswith("borderline")


def load_results(work, stamp=None) -> dict:
    """``{key: result}`` of the JSON files in ``work/results`` (with fingerprint ``stamp``; any if None).
    Unreadable files (a run killed mid-write leaves none: :func:`store_result` is atomic) are skipped."""
    out = {}
    for p in (Path(work) / "results").glob("*.json"):
        try:
            r = json.loads(p.read_text())
        except (OSError, json.JSONDecodeError):
            continue
        if stamp is None or r.get("fingerprint") == stamp:
            out[r["key"]] = r
    return out


def store_result(work, result: dict) -> Path:
    """Write ``result`` to ``work/results/KEY.json`` atomically (temporary file, then rename)."""
    path = Path(work) / "results" / f"{result['key']}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(result, default=float))
    os.replace(tmp, path)
    return path


def run_cases(todo, run_case, work, stamp: str, workers: int, describe, extra_args=()) -> list:
    """Run ``run_case(case, str(work), stamp, *extra_args)`` for each case of ``todo`` whose result
    with fingerprint ``stamp`` is not stored yet, on ``workers`` spawned processes; store each result
    as it comes (:func:`store_result`) and log one line per case (``describe(result)``, with the
    elapsed time and an ETA) to stdout and ``work/progress.txt``. A failing case is logged and
    skipped, not fatal. Returns the results of ``todo`` that exist, in its order."""
    work = Path(work)
    (work / "results").mkdir(parents=True, exist_ok=True)
    done = load_results(work, stamp)
    pending = [c for c in todo if c.key not in done]
    progress = work / "progress.txt"

    def say(msg):
        print(msg, flush=True)
        with open(progress, "a") as fh:
            fh.write(msg + "\n")
    say(f"{time.strftime('%H:%M:%S')} {len(todo)} cases, {len(todo) - len(pending)} done before (fingerprint "
        f"{stamp}), {len(pending)} to run on {workers} worker(s)")
    t0 = time.perf_counter()
    if pending:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed
        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
            futures = {pool.submit(run_case, c, str(work), stamp, *extra_args): c for c in pending}
            for j, fut in enumerate(as_completed(futures), 1):
                try:
                    r = fut.result()
                except Exception as exc:                     # one bad case must not lose the others
                    say(f"[{j}/{len(pending)}] {futures[fut].key}: FAILED {type(exc).__name__}: {exc}")
                    continue
                store_result(work, r)
                done[r["key"]] = r
                el = time.perf_counter() - t0
                say(f"{time.strftime('%H:%M:%S')} [{j}/{len(pending)}] {r['key']}: {describe(r)}; elapsed "
                    f"{el / 60:.1f} min, ETA {el / j * (len(pending) - j) / 60:.1f} min")
    return [done[c.key] for c in todo if c.key in done]


def row_name(result: dict) -> str:
    """Confusion row of a result: its hidden effect, or ``control-BASE``."""
    return result["effect"] or f"control-{result['base']}"


def confusion(results, rows, columns) -> dict:
    """``{row: {column: count}}`` of the verdict classes (``result["vehsim"]["class"]``) per row of
    ``rows`` that has results; a class outside ``columns`` (an effect without a column) counts as
    ``partly``."""
    out = {}
    for name in rows:
        sel = [r for r in results if row_name(r) == name]
        if not sel:
            continue
        counts = {c: 0 for c in columns}
        for r in sel:
            c = r["vehsim"]["class"]
            counts[c if c in counts else "partly"] += 1
        out[name] = counts
    return out


def upper95(k: int, n: int) -> float:
    """One-sided 95 % upper confidence bound of a rate seen ``k`` times in ``n`` (Clopper-Pearson:
    ``Beta(0.95; k + 1, n - k)``; 1 when ``n = 0`` or ``k = n``). 0 of 12 gives 22 %."""
    from scipy.stats import beta
    return float(beta.ppf(0.95, k + 1, n - k)) if n and k < n else 1.0


def binomial_se(p: float, n: int) -> float:
    """Standard error ``sqrt(p (1 - p) / n)`` of a rate ``p`` over ``n`` cases (0 for n = 0)."""
    return float(np.sqrt(p * (1.0 - p) / n)) if n else 0.0


def ensemble_summary(results, rows, columns) -> dict:
    """The figures every calibration reports for one ensemble's ``results``: ``cases``,
    ``confusion`` (:func:`confusion`), ``controls``, ``false_positives`` (controls where an effect
    was named), ``false_positive_rate`` with ``false_positive_rate_upper95`` (:func:`upper95`),
    ``false_positive_verdicts``, ``borderline`` (:func:`is_borderline`) and ``borderline_rate``
    with its ``borderline_rate_upper95``, and ``diagnose_seconds_median``. Power is the driver's."""
    rs = list(results)
    controls = [r for r in rs if r["effect"] is None]
    fp = [r for r in controls if r["vehsim"]["missing_effect"]]
    borderline = sum(is_borderline(r["vehsim"]) for r in rs)
    return {
        "cases": len(rs), "confusion": confusion(rs, rows, columns),
        "controls": len(controls), "false_positives": len(fp),
        "false_positive_rate": len(fp) / max(len(controls), 1),
        "false_positive_rate_upper95": upper95(len(fp), len(controls)),
        "false_positive_verdicts": [f"{r['key']}: {r['vehsim']['missing_effect']}" for r in fp],
        "borderline": borderline, "borderline_rate": borderline / max(len(rs), 1),
        "borderline_rate_upper95": upper95(borderline, len(rs)),
        "diagnose_seconds_median": float(np.median([r["seconds"]["diagnose"] for r in rs])) if rs else None,
    }


def plot_confusion(ax, conf: dict, columns, title: str):
    """Draw the confusion counts ``conf`` (:func:`confusion`) on ``ax``: rows the hidden effect,
    columns the verdict class, shade the row fraction, the count written in each non-empty cell."""
    rows = [r for r in conf if sum(conf[r].values())]
    M = np.array([[conf[r][c] for c in columns] for r in rows], float).reshape(len(rows), len(columns))
    frac = M / np.maximum(M.sum(axis=1, keepdims=True), 1)
    ax.imshow(frac, cmap="Blues", vmin=0, vmax=1, aspect="auto")
    for a in range(M.shape[0]):
        for b in range(M.shape[1]):
            if M[a, b]:
                ax.text(b, a, f"{int(M[a, b])}", ha="center", va="center",
                        color="white" if frac[a, b] > 0.6 else "black", fontsize=8)
    ax.set_xticks(range(len(columns)), [c.replace("_", "\n") for c in columns], fontsize=7)
    ax.set_yticks(range(len(rows)), rows, fontsize=8)
    ax.set_xlabel("vehsim verdict")
    ax.set_title(title, fontsize=9)
