"""The Markdown table of one or more ``python -m fuzz all --summary`` files (figures summed per
target over the runs):

    python -m fuzz.report run1.json [run2.json ...]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from fuzz.targets import TARGETS


def table(paths: list[str]) -> str:
    """Rows per target: executions, seconds, execs/s, highest coverage, peak RSS, outcomes."""
    rows: dict[str, dict] = {}
    for path in paths:
        for r in json.loads(Path(path).read_text()):
            row = rows.setdefault(r["target"], {"execs": 0, "seconds": 0.0, "cov": 0, "ft": 0,
                                                "rss": 0, "status": []})
            row["execs"] += r["executions"] or 0
            row["seconds"] += r["seconds"]
            row["cov"] = max(row["cov"], r["coverage"] or 0)
            row["ft"] = max(row["ft"], r["features"] or 0)
            row["rss"] = max(row["rss"], r["peak_rss_mb"] or 0)
            row["status"].append("ok" if r["status"] == "ok" else "finding")
    out = ["| target | limit/call | executions | seconds | execs/s | cov | ft | peak RSS MB | "
           "runs |", "|---|---|---|---|---|---|---|---|---|"]
    for name, row in rows.items():
        rate = row["execs"] / row["seconds"] if row["seconds"] else 0
        limit = f"{TARGETS[name].limit:g} s" if name in TARGETS else "?"
        out.append(f"| {name} | {limit} | {row['execs']:,} | {row['seconds']:.0f} | {rate:,.0f} "
                   f"| {row['cov']} | {row['ft']} | {row['rss']} | {', '.join(row['status'])} |")
    return "\n".join(out)


if __name__ == "__main__":
    print(table(sys.argv[1:]))
