"""The adaptation engine's file formats: a stream's AQoS, usage environments and UCDs."""

from __future__ import annotations

from facecast.codec.formats import FileFormat, Source, dia_description


def _aqos(head: bytes) -> bool:
    return dia_description(head, "AdaptationQoSType")


def _ued(head: bytes) -> bool:
    return dia_description(head, "UsageEnvironmentType")


def _ucd(head: bytes) -> bool:
    return dia_description(head, "UCDType")


def _load_aqos(source: Source):
    from facecast.adaptation.decision import aqos_from_xml

    return aqos_from_xml(source.data(), source.name)


def _load_ued(source: Source):
    from facecast.adaptation.context import context_from_xml

    return context_from_xml(source.data(), source.name)


def _load_ucd(source: Source):
    from facecast.adaptation.decision import ucd_from_xml

    return ucd_from_xml(source.data(), source.name)


# ---------------------------------------------------------------------------------- describing
def _describe_aqos(source: Source) -> dict:
    from facecast.adaptation.decision import LookUpTable, aqos_from_xml

    aqos = aqos_from_xml(source.data(), source.name)
    pins = [{"id": p.id, "kind": p.kind, "labels": list(p.labels) or None,
             "values": None if p.labels else [float(v) for v in p.values], "unit": p.unit or None}
            for p in aqos.pins.values()]
    tables = sum(isinstance(m, LookUpTable) for m in aqos.modules)
    return {"kind": "MPEG-21 AQoS (adaptation QoS of a stream)",
            "stream": {k: v for k, v in aqos.attributes.items()}, "pins": pins,
            "modules": len(aqos.modules), "look_up_tables": tables,
            "stack_functions": len(aqos.modules) - tables}


def _aqos_text(facts: dict) -> list[str]:
    out = [f"file:      {facts['file']}", f"kind:      {facts['kind']}"]
    if facts["stream"]:
        out.append("stream:    " + ", ".join(f"{k} {v}" for k, v in facts["stream"].items()))
    for kind in ("decision", "input", "output"):
        pins = [p for p in facts["pins"] if p["kind"] == kind]
        if pins:
            out.append(f"{kind} pins: {len(pins)}")
            out += [f"  {p['id']:<22s} " + (" ".join(p["labels"]) if p["labels"]
                                             else " ".join(f"{v:g}" for v in p["values"]) or "-")
                    + (f" ({p['unit']})" if p["unit"] else "") for p in pins]
    out.append(f"modules:   {facts['modules']} ({facts['look_up_tables']} look-up tables, "
               f"{facts['stack_functions']} stack functions)")
    return out


def context_facts(ctx) -> dict:
    """A usage environment's limits as JSON values (None for unknown or unlimited)."""
    from facecast.mpeg4.loa import REGIONS

    def rate(bits: float | None) -> float | None:
        return None if bits is None or bits == float("inf") else float(bits)

    return {
        "display": list(ctx.display) if ctx.display else None,
        "refresh_rate": ctx.refresh_rate or None,
        "rendering": sorted(ctx.rendering), "decoding": sorted(ctx.decoding),
        "processing_class": ctx.processing_class,
        "processing_budget": None if ctx.processing_budget == float("inf")
        else float(ctx.processing_budget),
        "batteries": bool(ctx.running_on_batteries), "battery_seconds": ctx.battery_seconds,
        "bandwidth": rate(ctx.bandwidth), "capacity": rate(ctx.capacity),
        "region_of_interest": [REGIONS[r] for r in ctx.region_of_interest],
        "animation_emphasis": ctx.animation_emphasis}


def context_lines(facts: dict) -> list[str]:
    """A usage environment's limits as lines for people (from :func:`context_facts`)."""
    def rate(bits: float | None) -> str:
        return "unknown" if bits is None else f"{bits:,.0f} bit/s"

    budget = facts["processing_budget"]
    return [
        f"display:   {'x'.join(map(str, facts['display'])) if facts['display'] else 'unknown'}"
        + (f" at {facts['refresh_rate']:g} Hz" if facts["refresh_rate"] else ""),
        f"renders:   {' '.join(facts['rendering']) or 'unknown (any)'}",
        f"decodes:   {', '.join(facts['decoding']) or 'unknown'}",
        f"processing: class {facts['processing_class']} ("
        + ("no limit" if budget is None else f"{budget:,.0f} FAP values/s") + ")",
        "power:     " + ("batteries" + (f", {facts['battery_seconds']:g} s left"
                                         if facts["battery_seconds"] is not None else "")
                          if facts["batteries"] else "mains"),
        f"bandwidth: {rate(facts['bandwidth'])} available, capacity {rate(facts['capacity'])}",
        "interest:  " + (" ".join(facts["region_of_interest"]) or "-")
        + f", animation emphasis {facts['animation_emphasis']:g}",
    ]


def _describe_ued(source: Source) -> dict:
    return {"kind": "MPEG-21 usage environment (UED)", **context_facts(_load_ued(source))}


def _ued_text(facts: dict) -> list[str]:
    return [f"file:      {facts['file']}", f"kind:      {facts['kind']}"] + context_lines(facts)


def _describe_ucd(source: Source) -> dict:
    ucd = _load_ucd(source)
    return {"kind": "MPEG-21 universal constraints (UCD)",
            "limits": [{"name": lim.name, "program": list(lim.program)} for lim in ucd.limits],
            "goals": [{"sense": goal.sense, "program": list(goal.program)}
                      for goal in ucd.goals]}


def _ucd_text(facts: dict) -> list[str]:
    out = [f"file:      {facts['file']}", f"kind:      {facts['kind']}",
           f"limits:    {len(facts['limits'])}"]
    out += [f"  {lim['name']:<22s} {' '.join(lim['program'])}" for lim in facts["limits"]]
    out.append(f"goals:     {len(facts['goals'])}")
    out += [f"  {goal['sense']:<22s} {' '.join(goal['program'])}" for goal in facts["goals"]]
    return out


ADAPTATION_FORMATS: tuple[FileFormat, ...] = (
    FileFormat("aqos", "MPEG-21 AQoS (adaptation QoS of a stream)", (".aqos.xml",), _aqos,
               _load_aqos, _describe_aqos, _aqos_text),
    FileFormat("ued", "MPEG-21 usage environment (UED)", (".ued.xml",), _ued, _load_ued,
               _describe_ued, _ued_text),
    FileFormat("ucd", "MPEG-21 universal constraints (UCD)", (".ucd.xml",), _ucd, _load_ucd,
               _describe_ucd, _ucd_text),
)
