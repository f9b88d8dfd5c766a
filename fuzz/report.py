"""The Markdown table of one or more ``python -m fuzz all --summary`` files (figures summed per
target over the runs), or of a long run's ledgers (fuzz/campaign.py):

    python -m fuzz.report run1.json [run2.json ...]
    python -m fuzz.report --campaign DIR [--total-runs 1000000]
    python -m fuzz.report --campaign DIR --fixed TARGET ARTIFACT "the fix"   # close a finding
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from fuzz.campaign import executions, open_findings, read_ledger, write_ledger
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


def campaign_rows(folder: Path, total: int) -> list[dict]:
    """Per target of a campaign folder (in the order of TARGETS): its cumulative figures."""
    rows = []
    for name in [*TARGETS, *sorted(p.name for p in folder.iterdir() if p.name not in TARGETS)]:
        if not (folder / name / "ledger.json").exists():
            continue
        ledger = read_ledger(folder / name)
        chunks = ledger["chunks"]
        execs = executions(ledger)
        cpu = sum(c.get("cpu_seconds", c["wall_seconds"]) for c in chunks)
        fuzzing = sum(c["wall_seconds"] for c in chunks)
        last = next((c for c in reversed(chunks) if c["cov"] is not None), {})
        findings = [a for c in chunks for a in c["findings"]]
        rate = execs / fuzzing if fuzzing else 0.0
        rows.append({"target": name, "chunks": len(chunks), "executions": execs,
                     "cpu_hours": cpu / 3600, "wall_hours": fuzzing / 3600, "execs_per_s": rate,
                     "cov": last.get("cov"), "ft": last.get("ft"),
                     "peak_rss_mb": max((c["peak_rss_mb"] or 0 for c in chunks), default=0),
                     "findings": len(findings), "all_findings": findings,
                     "open": open_findings(ledger),
                     "fixed": ledger["fixed"], "reached": execs >= total,
                     "hours_left": max(0, total - execs) / rate / 3600 if rate else None})
    return rows


def campaign_table(folder: Path, total: int) -> str:
    """The Markdown table of a campaign: executions, hours, rate, last cov/ft, findings."""
    out = ["| target | executions | chunks | CPU hours | execs/s | cov | ft | peak RSS MB | "
           f"findings (open) | {total:,} reached | hours still needed |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in campaign_rows(folder, total):
        left = "—" if r["reached"] else (f"{r['hours_left']:.1f}" if r["hours_left"] is not None
                                          else "?")
        out.append(f"| {r['target']} | {r['executions']:,} | {r['chunks']} | "
                   f"{r['cpu_hours']:.2f} | {r['execs_per_s']:,.0f} | {r['cov']} | {r['ft']} | "
                   f"{r['peak_rss_mb']} | {r['findings']} ({len(r['open'])}) | "
                   f"{'yes' if r['reached'] else 'no'} | {left} |")
    notes = [f"- {r['target']}: `{a}`: " + (f"fixed: {r['fixed'][a]}" if a in r["fixed"]
                                           else "**open**")
             for r in campaign_rows(folder, total) for a in r["all_findings"]]
    return "\n".join(out + ([""] + notes if notes else []))


def main(argv: list[str]) -> int:
    """The command line."""
    p = argparse.ArgumentParser(prog="python -m fuzz.report")
    p.add_argument("summaries", nargs="*", help="'python -m fuzz all --summary' files")
    p.add_argument("--campaign", type=Path, help="a long run's folder (python -m fuzz --campaign)")
    p.add_argument("--total-runs", type=int, default=1_000_000)
    p.add_argument("--fixed", nargs=3, metavar=("TARGET", "ARTIFACT", "FIX"),
                   help="mark a campaign finding fixed (it no longer counts as open)")
    args = p.parse_args(argv)
    if args.campaign:
        if args.fixed:
            target, artifact, fix = args.fixed
            ledger = read_ledger(args.campaign / target)
            if not any(artifact in c["findings"] for c in ledger["chunks"]):
                print(f"{target}: no finding {artifact!r} in its ledger", file=sys.stderr)
                return 2
            ledger["fixed"][artifact] = fix
            write_ledger(args.campaign / target, ledger)
        print(campaign_table(args.campaign, args.total_runs))
        return 0
    print(table(args.summaries))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
