"""What each run was, for ``rigctl compare`` and ``rigctl report``: manoeuvre, scenario, controller, backend.

Metrics side by side mean nothing without them: a dry and a wet run, or an anti-skid and an open-loop run,
differ in stop distance for reasons the numbers alone do not show. Read from the runner's summary and the
``run``, ``manoeuvre`` and ``scenario`` metadata (docs/log-format.md); a log without them gives None.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from rigctl.runlog.reader import Run

IDENTITY_KEYS = ("manoeuvre", "scenario", "controller", "backend")


def scenario_name(run: Run) -> str | None:
    """The scenario's file stem; the rig (no scenario) is ``none``; an unnamed one its description."""
    meta = run.metadata.get("scenario")
    if meta is None:
        return None
    path = meta.get("path") or ""
    if path:
        return Path(path).stem
    text = meta.get("json") or ""
    if not text:
        return "none"
    try:
        data = json.loads(text)
    except ValueError:
        return None
    desc = data.get("description") if isinstance(data, dict) else None
    return str(desc) if desc else "default"


def run_identity(run: Run) -> dict[str, Any]:
    """``manoeuvre``, ``scenario``, ``controller`` and ``backend`` of one run (None where the log is silent)."""
    summary, meta_run = run.summary, run.metadata.get("run", {})
    manoeuvre = summary.get("manoeuvre") or run.metadata.get("manoeuvre", {}).get("name")
    return {
        "manoeuvre": manoeuvre,
        "scenario": scenario_name(run),
        "controller": summary.get("controller") or meta_run.get("controller"),
        "backend": summary.get("backend") or meta_run.get("backend"),
    }


def nested_value(value: Any) -> Any:
    """A summary value as JSON data: text holding a JSON object or list (how the run log stores nested
    values such as ``loop`` and ``interlocks``; older logs hold Python's repr of them) becomes that object,
    so ``report --json`` and ``compare --json`` print ``{"cycles": 6539, ...}``, never a quoted repr."""
    if isinstance(value, str) and value[:1] == '"':  # JSON text of the text of the object (older logs)
        try:
            inner = json.loads(value)
        except ValueError:
            return value
        return nested_value(inner) if isinstance(inner, str) and inner[:1] in ("{", "[") else value
    if not isinstance(value, str) or value[:1] not in ("{", "["):
        return value
    try:
        return json.loads(value)
    except ValueError:
        pass
    import ast

    try:
        parsed = ast.literal_eval(value)
    except (ValueError, SyntaxError, MemoryError, RecursionError):
        return value
    return parsed if isinstance(parsed, dict | list) else value


def json_report(report: dict[str, Any]) -> dict[str, Any]:
    """``report`` with every nested value as JSON data (see :func:`nested_value`)."""
    return {k: nested_value(v) for k, v in report.items()}
