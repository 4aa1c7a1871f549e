"""One batch case in a worker, and its line in the batch summary.

:func:`run_case` rehearses a :class:`~rehearsal.batch.manifest.Case` into a private
temporary folder and returns what it made as bytes (:class:`CaseOutput`): the batch
driver writes them into ``DIR/<name>/`` itself, atomically. Returning the files
rather than writing them in place keeps a case's folder whole or absent whatever
happens to the worker, and works on a Ray cluster whose nodes share no disk with the
driver.
"""
from __future__ import annotations

import math
import tempfile
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

from rehearsal.errors import RehearsalError

#: The file in every case folder that holds the case's summary entry (read by --resume).
CASE_FILE = "case.json"
STATUSES = ("ok", "alerts", "failed")


@dataclass(frozen=True)
class CaseOutput:
    """What a case made: its summary entry and its files (name -> bytes)."""

    entry: dict
    files: dict[str, bytes] = field(default_factory=dict)


def entry(name: str, status: str, *, error: str | None = None, alerts=(), final_pose=None,
          deep_quick_gap=None, runtime_s: float | None = None, **extra) -> dict:
    """A case's line in ``summary.json`` (DESIGN.md: name, status, error, alerts,
    final_pose, deep_quick_gap, runtime_s; more keys may follow)."""
    assert status in STATUSES, status
    return {"name": name, "status": status, "error": error, "alerts": list(alerts),
            "final_pose": final_pose, "deep_quick_gap": deep_quick_gap,
            "runtime_s": None if runtime_s is None else round(float(runtime_s), 3), **extra}


def failed(name: str, error: str, runtime_s: float | None = None, **extra) -> dict:
    return entry(name, "failed", error=error, runtime_s=runtime_s, **extra)


def deep_quick_gap(report: dict) -> dict | None:
    """How far quick-sim's and deep-sim's final poses lie apart (``mode = "both"``),
    and the largest per-command gap of the report's comparison; None for one engine."""
    final = report.get("final_pose", {})
    if "quick" not in final or "deep" not in final:
        return None
    q, d = final["quick"], final["deep"]
    dh = (d["heading_deg"] - q["heading_deg"] + 180.0) % 360.0 - 180.0
    comparison = report.get("comparison", {})
    return {"position_m": round(math.hypot(d["x"] - q["x"], d["y"] - q["y"]), 6),
            "heading_deg": round(dh, 6),
            "max_command_position_m": comparison.get("max_position_error_m"),
            "max_command_heading_deg": comparison.get("max_heading_error_deg")}


def report_entry(name: str, report: dict, runtime_s: float, output_errors: dict | None = None) -> dict:
    alerts = [{k: a[k] for k in ("severity", "code", "line", "command_index", "message")} for a in report["alerts"]]
    status = "alerts" if any(a["severity"] == "error" for a in alerts) else "ok"
    extra = {"output_errors": dict(output_errors)} if output_errors else {}
    return entry(name, status, alerts=alerts, final_pose=report["final_pose"],
                 deep_quick_gap=deep_quick_gap(report), runtime_s=runtime_s, **extra)


def run_case(case) -> CaseOutput:
    """Rehearse ``case`` (``rehearse(case.sequence, out=..., **case.options)``).

    A bad input (a missing sequence, a terrain that does not load: a RehearsalError)
    or any other exception gives a "failed" entry saying why; alerts are "alerts"
    (an error alert) or "ok". The status never depends on wall time, so the same case
    gives the same entry but for ``runtime_s``."""
    from rehearsal import precompile
    from rehearsal.outputs import forked
    from rehearsal.rehearse import rehearse

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="rehearsal-case-") as tmp, forked.serial(), precompile.serial():
        try:
            # a Path: a missing file is reported as missing, never parsed as sequence text
            report = rehearse(Path(case.sequence), out=tmp, progress=False, **case.options)
        except RehearsalError as exc:
            return CaseOutput(failed(case.name, str(exc), time.perf_counter() - t0))
        except Exception as exc:  # a bug, not bad input: keep the traceback beside the entry
            tb = "".join(traceback.format_exception(exc))
            return CaseOutput(failed(case.name, f"{type(exc).__name__}: {exc}", time.perf_counter() - t0),
                              {"error.txt": tb.encode()})
        runtime = time.perf_counter() - t0
        files = {p.name: p.read_bytes() for p in sorted(Path(tmp).iterdir()) if p.is_file()}
    return CaseOutput(report_entry(case.name, report.to_dict(), runtime, report.output_errors), files)
