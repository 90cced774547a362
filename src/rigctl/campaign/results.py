"""Campaign results as CI systems and analysts read them: failure text, JUnit XML, JSON lines, Parquet.

* :func:`cell_failures` — why a cell misses the acceptance, one line per figure (the text of a JUnit failure
  and of ``rigctl.testing``'s assertion messages: the same words wherever a cell fails).
* :func:`junit_xml` — one ``<testcase>`` per cell × controller, grouped in one ``<testsuite>`` per
  controller; a failing cell carries its figures in ``<failure>``. Valid against the JUnit schema CI systems
  read (``tests/data/junit.xsd``, the Jenkins/Ant one).
* :func:`result_row` / :func:`write_parquet` — one flat row per cell (Parquet via pyarrow, optional extra
  ``parquet``), readable with DuckDB or polars.
"""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from rigctl.base.errors import ConfigError
from rigctl.campaign import bench as _bench
from rigctl.campaign.bench import CellResult


def _fmt(x: float, spec: str = ".3f") -> str:
    return "∞" if not math.isfinite(x) else format(x, spec)


def cell_failures(
    r: CellResult, ratio_limit: float | None = None, lock_limit_s: float | None = None
) -> list[str]:
    """Each acceptance rule ``r`` breaks, with its figures (empty when the cell passes those limits)."""
    ratio_limit = _bench.RATIO_LIMIT if ratio_limit is None else ratio_limit
    lock_limit_s = _bench.LOCK_LIMIT_S if lock_limit_s is None else lock_limit_s
    out = []
    if not r.stopped:
        out.append(f"no stop within the bench's brake time (ideal stop {r.ideal_s_m:.2f} m): ratio ∞")
    elif r.ratio > ratio_limit:
        out.append(
            f"stop distance {r.s_stop_m:.2f} m vs ideal {r.ideal_s_m:.2f} m: ratio {_fmt(r.ratio)} > "
            f"{ratio_limit:.3f}"
        )
    if r.wheel_lock_s > lock_limit_s:
        out.append(f"wheel lock {r.wheel_lock_s:.3f} s > {lock_limit_s:.3f} s")
    return out


def cell_figures(r: CellResult) -> str:
    """The cell's figures on one line (a failure's context)."""
    return (
        f"ratio {_fmt(r.ratio)}, stop {_fmt(r.s_stop_m, '.2f')} m (ideal {r.ideal_s_m:.2f} m), "
        f"t_stop {_fmt(r.t_stop_s, '.2f')} s, wheel lock {r.wheel_lock_s:.3f} s, "
        f"peak creepage {_fmt(r.max_creepage, '.4f')}, valve travel {_fmt(r.valve_travel_bar, '.1f')} bar, "
        f"pressure travel {_fmt(r.pressure_travel_bar, '.1f')} bar"
    )


def describe_failure(
    r: CellResult,
    ratio_limit: float | None = None,
    lock_limit_s: float | None = None,
    plot: str | Path | None = None,
) -> str:
    """A failure message a reader understands without the code: cell, controller, rules broken, figures."""
    lines = [f"bench cell {r.cell!r} × controller {r.controller!r} misses the acceptance:"]
    lines += [f"  {x}" for x in cell_failures(r, ratio_limit, lock_limit_s) or ["(passes these limits)"]]
    lines.append(f"  figures: {cell_figures(r)}")
    lines.append(f"  cell: v0 {r.v0_kmh:g} km/h, axle load {r.axle_load_t:g} t, μ0 {r.mu0:g}")
    if plot is not None:
        lines.append(f"  plot: {plot}")
    return "\n".join(lines)


def junit_xml(
    results: Sequence[CellResult],
    plant: str,
    *,
    durations_s: Mapping[tuple[str, str], float] | None = None,
    errors: Mapping[tuple[str, str], str] | None = None,
) -> str:
    """JUnit XML: a ``<testsuites>`` with one ``<testsuite name="antiskid.CONTROLLER">`` per controller and one
    ``<testcase classname="antiskid.CONTROLLER" name=CELL>`` per cell; ``durations_s`` (cell, controller) →
    CPU or wall seconds for ``time``; ``errors`` (cell, controller) → a crash text (an ``<error>``)."""
    durations_s = durations_s or {}
    errors = errors or {}
    root = ET.Element("testsuites", name=f"rigctl bench antiskid ({plant})")
    by_ctrl: dict[str, list[CellResult]] = {}
    for r in results:
        by_ctrl.setdefault(r.controller, []).append(r)
    for cell_ctrl in errors:
        by_ctrl.setdefault(cell_ctrl[1], [])
    tot = {"tests": 0, "failures": 0, "errors": 0}
    for i, (ctrl, rs) in enumerate(by_ctrl.items()):
        errs = [(c, t) for (c, k), t in errors.items() if k == ctrl]
        n_fail = sum(not r.passed for r in rs)
        time_s = sum(durations_s.get((r.cell, ctrl), 0.0) for r in rs)
        suite = ET.SubElement(
            root,
            "testsuite",
            name=f"antiskid.{ctrl}",
            tests=str(len(rs) + len(errs)),
            failures=str(n_fail),
            errors=str(len(errs)),
            skipped="0",
            time=f"{time_s:.3f}",
            id=str(i),
            package="rigctl.bench",
            hostname="localhost",
            timestamp=_timestamp(),
        )
        props = ET.SubElement(suite, "properties")
        for k, v in (
            ("plant", plant),
            ("controller", ctrl),
            ("ratio_limit", str(_bench.RATIO_LIMIT)),
            ("wheel_lock_limit_s", str(_bench.LOCK_LIMIT_S)),
        ):
            ET.SubElement(props, "property", name=k, value=v)
        for r in rs:
            case = ET.SubElement(
                suite,
                "testcase",
                name=r.cell,
                classname=f"antiskid.{ctrl}",
                time=f"{durations_s.get((r.cell, ctrl), 0.0):.3f}",
            )
            if not r.passed:
                why = cell_failures(r)
                f = ET.SubElement(case, "failure", message="; ".join(why) or "fails", type="acceptance")
                f.text = describe_failure(r)
        for cell, text in errs:
            case = ET.SubElement(suite, "testcase", name=cell, classname=f"antiskid.{ctrl}", time="0.000")
            e = ET.SubElement(case, "error", message=text.splitlines()[0] if text else "error", type="crash")
            e.text = text
        ET.SubElement(suite, "system-out").text = ""
        ET.SubElement(suite, "system-err").text = ""
        tot["tests"] += len(rs) + len(errs)
        tot["failures"] += n_fail
        tot["errors"] += len(errs)
    for key, count in tot.items():
        root.set(key, str(count))
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _timestamp() -> str:
    from datetime import UTC, datetime

    return datetime.now(tz=UTC).strftime("%Y-%m-%dT%H:%M:%S")


def write_junit(path: str | Path, results: Sequence[CellResult], plant: str, **kw: Any) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(junit_xml(results, plant, **kw), encoding="utf-8")
    return p


# ---------------------------------------------------------------------------------------------- tables


def result_row(r: CellResult, **extra: Any) -> dict[str, Any]:
    """One flat row: the cell's figures, ``pass``, then ``extra`` (campaign columns: seed, plant, times)."""
    d = dataclasses.asdict(r)
    inner = d.pop("extra") or {}
    d["pass"] = r.passed
    d.update({f"extra_{k}": v for k, v in inner.items()})
    d.update(extra)
    return d


def _require_pyarrow() -> Any:
    try:
        import pyarrow as pa
        import pyarrow.parquet
    except ImportError:
        raise ConfigError(
            "--parquet needs pyarrow: pip install 'rigctl[parquet]' (or pip install pyarrow)"
        ) from None
    return pa


def write_parquet(path: str | Path, rows: Iterable[Mapping[str, Any]]) -> Path:
    """Rows of flat values (numbers, strings, booleans, None) as one Parquet table; nested values become JSON
    text so that every column has one type."""
    import json

    pa = _require_pyarrow()
    rows = list(rows)
    keys: list[str] = list(dict.fromkeys(k for r in rows for k in r))
    cols: dict[str, list[Any]] = {k: [] for k in keys}
    for r in rows:
        for k in keys:
            v = r.get(k)
            if isinstance(v, dict | list | tuple):
                v = json.dumps(v, default=str, sort_keys=True)
            cols[k].append(v)
    arrays = {}
    for k, vals in cols.items():
        try:
            arrays[k] = pa.array(vals)
        except (pa.ArrowInvalid, pa.ArrowTypeError):  # mixed types across rows: keep them as text
            arrays[k] = pa.array([None if v is None else str(v) for v in vals], type=pa.string())
    table = pa.table(arrays) if arrays else pa.table({})
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    pa.parquet.write_table(table, p)
    return p


# ---------------------------------------------------------------------------------------- a log folder


def _nested(v: Any) -> Any:
    """A nested summary value the log holds as text (JSON, or a quoted Python literal of a dict), as a dict."""
    if not isinstance(v, str) or "{" not in v:
        return v
    import ast
    import json

    text = v
    for _ in range(2):
        try:
            text = json.loads(text)
        except (ValueError, TypeError):
            break
        if not isinstance(text, str):
            return text
    try:
        lit = ast.literal_eval(text) if isinstance(text, str) else text
    except (ValueError, SyntaxError):
        return v
    return lit if isinstance(lit, dict) else v


def _flat(prefix: str, d: Mapping[str, Any], out: dict[str, Any]) -> None:
    for k, v in d.items():
        key = f"{prefix}{k}"
        v = _nested(v)
        if isinstance(v, Mapping):
            _flat(f"{key}.", v, out)
        else:
            out[key] = v


def _metadata_fast(path: Path) -> dict[str, dict[str, str]] | None:
    """The metadata records through the MCAP summary section's index (no pass over the messages); None when
    the file has no usable index (a run killed before its footer)."""
    from mcap.reader import make_reader

    try:
        with path.open("rb") as f:
            reader = make_reader(f)
            recs = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    except Exception:
        return None
    return recs if "summary" in recs else None


def run_summary_row(path: str | Path) -> dict[str, Any]:
    """One run log as one flat row: ``path``, ``truncated``, the summary's keys (nested ones dotted:
    ``loop.cycles``, ``interlocks.clamped_high``), then ``run.*`` (backend, clock, seed, controller) and
    ``versions.*`` (rigctl and library versions, git commit) — what trend analysis across controller
    versions groups by."""
    from rigctl.runlog.reader import decode_metadata_value, read_run

    p = Path(path)
    meta = _metadata_fast(p)
    truncated = False
    if meta is None:
        run = read_run(p)
        meta, truncated = run.metadata, run.truncated
    summary = {k: decode_metadata_value(v) for k, v in meta.get("summary", {}).items()}
    row: dict[str, Any] = {"path": str(p), "file": p.name, "truncated": truncated}
    _flat("", summary, row)
    for section in ("run", "versions"):
        for k, v in meta.get(section, {}).items():
            row[f"{section}.{k}"] = v
    return row


def collect_runs(log_dir: str | Path) -> list[dict[str, Any]]:
    """Every ``*.mcap`` under ``log_dir`` (recursively, sorted by path) as a row; a file that cannot be read
    at all becomes a row with ``error``."""
    d = Path(log_dir)
    if not d.is_dir():
        raise ConfigError(f"{d}: not a folder of run logs")
    rows = []
    for p in sorted(d.rglob("*.mcap")):
        try:
            rows.append(run_summary_row(p))
        except Exception as exc:
            rows.append({"path": str(p), "file": p.name, "error": f"{exc!r}"[:300]})
    return rows
