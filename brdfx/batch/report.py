"""A batch's summary: ``summary.json`` (the results table), ``summary.csv`` and ``report.html``.

The HTML report lists every material worst first: failed ones (with their one-line error), then by
the Eq. 5 relative RMSE in the glossy region, largest first, then those without one; each row shows the
mean multi-angle ΔE00 of the fit (ASTM E2194 geometries) where the step measured one, and the
quick renderer's thumbnail (:mod:`brdfx.render`) when the task made an artifact with the direction
signature. It is one self-contained page whose images are the materials' ``thumbnail.png`` files.
"""

from __future__ import annotations

import csv
import html
import io
import json
import math
from pathlib import Path

from brdfx.fileio import atomic_write_text

CSV_COLUMNS = ("material", "name", "task", "status", "eq5", "de00", "seconds", "error", "output", "worker")
STATUS_RANK = {"failed": 0, "done": 1, "skipped": 1, "duplicate": 2}


def worst_first(rows: list[dict]) -> list[dict]:
    """Failed rows, then by Eq. 5 error (largest first), then rows without one; duplicates last."""
    def rank(row: dict):
        eq5 = row.get("eq5")
        return (STATUS_RANK.get(row["status"], 0), eq5 is None, -(eq5 if eq5 is not None else 0.0))

    return sorted(rows, key=rank)


def _csv(rows: list[dict]) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, CSV_COLUMNS, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


def _html(rows: list[dict]) -> str:
    counts = {s: sum(r["status"] == s for r in rows) for s in ("done", "skipped", "duplicate", "failed")}
    task = rows[0]["task"] if rows else ""
    lines = ["<!doctype html>", '<html lang="en"><head><meta charset="utf-8">',
             f"<title>brdfx batch {html.escape(task)}: {len(rows)} materials</title>", "<style>",
             "body{font:14px system-ui,sans-serif;margin:1.5em;color:#222}table{border-collapse:collapse}",
             "td,th{padding:4px 10px;border-bottom:1px solid #ddd;text-align:left;vertical-align:middle}",
             "td.num{text-align:right;font-variant-numeric:tabular-nums}img{width:64px;height:64px;display:block}",
             ".failed td{background:#fde8e8}.bar{background:#e07b39;height:8px;display:inline-block}",
             "</style></head><body>",
             f"<h1>brdfx batch {html.escape(task)}</h1>",
             "<p>" + ", ".join(f"{n} {s}" for s, n in counts.items() if n) + ". Sorted worst first: failures, then "
             "the Eq. 5 relative RMSE in the glossy region (largest first).</p>",
             "<table><tr><th></th><th>material</th><th>status</th><th>Eq. 5 glossy RRMSE</th><th></th>"
             "<th>multi-angle ΔE00</th><th>seconds</th><th>outputs / error</th></tr>"]
    errors = [r["eq5"] for r in rows if r.get("eq5") is not None and math.isfinite(r["eq5"])]
    top = max(errors, default=1.0) or 1.0
    for row in worst_first(rows):
        key = Path(row["output"]).name
        image = f'<img src="{html.escape(key)}/{html.escape(row["thumbnail"])}" alt="">' if row.get("thumbnail") else ""
        eq5 = row.get("eq5")
        bar = f'<span class="bar" style="width:{100 * eq5 / top:.0f}px"></span>' if eq5 is not None else ""
        detail = html.escape(row["error"]) if row.get("error") else ", ".join(
            f'<a href="{html.escape(key)}/{html.escape(f)}">{html.escape(f)}</a>' for f in row.get("files", []))
        seconds = f"{row['seconds']:.2f}" if row.get("seconds") is not None else ""
        de00 = f"{row['de00']:.2f}" if row.get("de00") is not None else ""
        lines.append(f'<tr class="{html.escape(row["status"])}"><td>{image}</td><td>{html.escape(row["material"])}</td>'
                     f'<td>{html.escape(row["status"])}</td><td class="num">{"" if eq5 is None else f"{eq5:.4f}"}</td>'
                     f'<td>{bar}</td><td class="num">{de00}</td><td class="num">{seconds}</td><td>{detail}</td></tr>')
    lines += ["</table>", "</body></html>", ""]
    return "\n".join(lines)


def write_summary(folder: str | Path, rows: list[dict]) -> list[Path]:
    """Write ``summary.json``, ``summary.csv`` and ``report.html`` into ``folder``; returns their paths."""
    folder = Path(folder)
    return [atomic_write_text(folder / "summary.json", json.dumps(rows, indent=1) + "\n"),
            atomic_write_text(folder / "summary.csv", _csv(rows)),
            atomic_write_text(folder / "report.html", _html(rows))]
