"""``facecast profiles``: the shipped device profiles (UEDs) and their limits."""

from __future__ import annotations

import argparse

from facecast.cli.common import print_json, say


def profile_facts() -> list[dict]:
    """Each shipped profile's limits, in the order of PROFILES, as JSON values."""
    from facecast.adaptation.context import PROFILES, read_context
    from facecast.adaptation.formats import context_facts

    return [{"profile": name, **context_facts(read_context(name))} for name in PROFILES]


def table(rows: list[dict]) -> list[str]:
    """The profiles as a table for people: display, rendering modes, processing, drawing,
    bandwidth, start-up wait."""
    def rate(bits: float | None) -> str:
        return "unknown" if bits is None else f"{bits:,.0f} bit/s"

    def drawing(triangles: float | None) -> str:
        return "no limit" if triangles is None else f"{triangles:,.0f} triangles/s"

    cells = [("profile", "display", "renders", "processing", "drawing", "bandwidth", "capacity",
              "start-up", "power")]
    for r in rows:
        budget = r["processing_budget"]
        cells.append((
            r["profile"],
            "x".join(map(str, r["display"])) if r["display"] else "unknown",
            " ".join(r["rendering"]) or "any",
            f"class {r['processing_class']} ("
            + ("no limit" if budget is None else f"{budget:,.0f} FAP values/s") + ")",
            drawing(r["triangle_rate"]), rate(r["bandwidth"]), rate(r["capacity"]),
            f"{r['startup_delay']:g} s",
            "batteries" if r["batteries"] else "mains"))
    widths = [max(len(row[k]) for row in cells) for k in range(len(cells[0]))]
    return ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip()
            for row in cells]


def run(args: argparse.Namespace) -> int:
    """List the shipped device profiles with their limits."""
    rows = profile_facts()
    if args.json:
        for row in rows:
            print_json(row)
    else:
        say(*table(rows))
        say("", "give one to adapt --context NAME or fetch --context NAME; each is a UED in "
            "facecast/schemas/ued/ (facecast info describes it)")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``profiles`` subcommand."""
    p = sub.add_parser("profiles", help="list the shipped device profiles and their limits",
                       description="List the device profiles facecast ships (the contexts "
                       "adapt --context and fetch --context accept by name): display, "
                       "rendering modes, processing class and budget, drawing budget "
                       "(triangles/s), bandwidth, the start-up wait for the face.")
    p.add_argument("--json", action="store_true",
                   help="one JSON object per profile and line, for scripts")
    p.set_defaults(func=run)
