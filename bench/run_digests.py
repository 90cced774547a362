"""Five lockstep runs' summaries and MCAP digests, for "every run bit-identical" (issues 10, 16). Never a test.

The speed passes change no float: this prints (or stores with ``--out FILE``) what a tree's five runs give —
``paper-150kmh-12t`` with and without the log, ``paper-100kmh-12t`` on ``low-adhesion-patch``,
``paper-50kmh-12t`` with ``fault-sensor-dropout-wheel`` and with ``fault-stuck-valve`` — each run's summary
(every key but the log's file name) and every MCAP topic's message count and payload digest (``/events``
without its wall-clock time and file, as ``tests/test_compiled_build.py`` compares them). ``--compare FILE``
exits 1 naming every difference against an earlier ``--out``.

Usage: python bench/run_digests.py [--src SRC] [--out FILE] [--compare FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from rigctl.runlog.reader import topic_digests

ROOT = Path(__file__).resolve().parents[1]

RUNS: dict[str, tuple[str, ...]] = {
    "dry-150": ("paper-150kmh-12t",),
    "dry-150-nolog": ("paper-150kmh-12t", "--no-log"),
    "low-adhesion": ("paper-100kmh-12t", "--scenario", "low-adhesion-patch"),
    "dropout": ("paper-50kmh-12t", "--scenario", "fault-sensor-dropout-wheel"),
    "stuck-valve": ("paper-50kmh-12t", "--scenario", "fault-stuck-valve"),
}


def one(src: Path, args: tuple[str, ...]) -> dict[str, Any]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("RIGCTL_")}
    env["PYTHONPATH"] = str(src)
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "rigctl", "run", *args, "--clock", "lockstep", "--json"]
        if "--no-log" not in args:
            cmd += ["--log-dir", tmp]
        res = subprocess.run(cmd, cwd=tmp, env=env, capture_output=True, text=True, check=False)
        if res.returncode not in (0, 1):
            raise SystemExit(f"{args}: exit {res.returncode}\n{res.stderr[-3000:]}")
        summary = dict(json.loads(res.stdout))
        log = summary.pop("log", None)
        out: dict[str, Any] = {"summary": summary}
        if log:
            out["topics"] = {t: list(v) for t, v in topic_digests(log).items()}
        return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--src", type=Path, default=ROOT / "src")
    ap.add_argument("--out", type=Path)
    ap.add_argument("--compare", type=Path)
    a = ap.parse_args()
    res = {name: one(a.src, args) for name, args in RUNS.items()}
    text = json.dumps(res, indent=1, sort_keys=True)
    if a.out:
        a.out.write_text(text)
    if not a.compare:
        if not a.out:
            print(text)
        return
    ref = json.loads(a.compare.read_text())
    bad = 0
    for name in RUNS:
        for part in ("summary", "topics"):
            x, y = ref[name].get(part, {}), res[name].get(part, {})
            for k in sorted(set(x) | set(y)):
                if x.get(k) != y.get(k):
                    bad += 1
                    print(f"{name} {part} {k}: {x.get(k)!r} -> {y.get(k)!r}")
    print(f"{len(RUNS)} runs: {'equal' if not bad else f'{bad} differences'}")
    raise SystemExit(1 if bad else 0)


if __name__ == "__main__":
    main()
