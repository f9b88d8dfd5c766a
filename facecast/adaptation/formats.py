"""The adaptation engine's file formats: a stream's AQoS, usage environments and UCDs."""

from __future__ import annotations

from facecast.codec.formats import FileFormat, Source, dia_description, xml_root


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
        "animation_emphasis": ctx.animation_emphasis,
        "triangle_rate": None if ctx.triangle_rate == float("inf") else float(ctx.triangle_rate),
        "startup_delay": float(ctx.startup_delay)}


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
        "drawing:   " + ("no limit" if facts.get("triangle_rate") is None
                         else f"{facts['triangle_rate']:,.0f} triangles/s")
        + (f"; waits {facts['startup_delay']:g} s for a face" if "startup_delay" in facts
           else ""),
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


def _didl(head: bytes) -> bool:
    return xml_root(head) == "DIDL"


def _load_didl(source: Source):
    from facecast.adaptation.didl import item_from_xml

    return item_from_xml(source.data(), source.name)


def _describe_didl(source: Source) -> dict:
    from facecast.adaptation.didl import item_from_xml

    item = item_from_xml(source.data(), source.name)
    base = source.path.parent if source.path is not None else None
    streams = [_stream_facts(s, base) for s in item.streams]
    decision = None
    if item.decision is not None:
        decision = {"context": item.decision.context, "feasible": item.decision.feasible,
                    "choices": {pin: label or f"{value:g}" for pin, value, label in
                                item.decision.choices}}
    return {"kind": "MPEG-21 Digital Item (DIDL)", "id": item.id, "streams": streams,
            "decision": decision}


def _stream_facts(stream, base) -> dict:
    """A stream of an item: its files, their sizes, and what its AQoS offers."""
    from facecast.adaptation.decision import LookUpTable, aqos_from_xml
    from facecast.adaptation.didl import resolve_ref
    from facecast.errors import FacecastError

    facts: dict = {"role": stream.role, "ref": stream.ref, "mime_type": stream.mime_type,
                   "gbsd": stream.gbsd, "aqos": stream.aqos, "bytes": None, "pins": None,
                   "levels": None}
    if base is None:
        return facts
    try:
        facts["bytes"] = resolve_ref(base, stream.ref).stat().st_size
    except (FacecastError, OSError) as exc:
        facts["missing"] = str(exc)
    if stream.aqos is None:
        return facts
    try:
        aqos = aqos_from_xml(resolve_ref(base, stream.aqos).read_bytes(), stream.aqos)
    except (FacecastError, OSError) as exc:
        facts["aqos_error"] = str(exc)
        return facts
    facts["pins"] = {p.id: list(p.labels) or [f"{v:g}" for v in p.values]
                     for p in aqos.decision_pins()}
    level = aqos.pins.get("MESH_LEVEL")
    if level is not None:
        table = next((m for m in aqos.modules if isinstance(m, LookUpTable)
                      and m.axes == ("MESH_LEVEL",)), None)
        rows = []
        for k, v in enumerate(level.values):
            row = {"level": level.label(v)}
            for name, key in (("TRIANGLES_MESH", "triangles"), ("VERTICES_MESH", "vertices"),
                              ("BYTES_MESH", "bytes"), ("ERROR_MESH", "error")):
                if table is not None and name in table.contents:
                    row[key] = float(table.contents[name][k])
            rows.append(row)
        facts["levels"] = rows
    return facts


def _didl_text(facts: dict) -> list[str]:
    out = [f"file:      {facts['file']}", f"kind:      {facts['kind']}",
           f"item:      {facts['id']}"]
    for s in facts["streams"]:
        size = f", {s['bytes']:,} bytes" if s.get("bytes") is not None else ""
        out.append(f"{s['role']}:" + " " * (10 - len(s["role"])) + f"{s['ref']} "
                   f"({s['mime_type']}{size})")
        out.append(f"  gBSD {s['gbsd'] or '-'}, AQoS {s['aqos'] or '-'}")
        for key in ("missing", "aqos_error"):
            if s.get(key):
                out.append(f"  {key.replace('_', ' ')}: {s[key]}")
        for row in s.get("levels") or []:
            figures = [f"{row[k]:,.0f} {k}" for k in ("triangles", "vertices", "bytes")
                       if k in row]
            if "error" in row:
                figures.append(f"error {row['error']:.4g} of the face's size")
            out.append(f"  level {row['level']}: " + ", ".join(figures))
        if s.get("pins"):
            out.append("  AQoS pins: " + "; ".join(f"{k} {' '.join(v)}"
                                                   for k, v in s["pins"].items()))
    if facts.get("decision"):
        d = facts["decision"]
        out.append(f"adapted:   for {d['context']}"
                   + ("" if d["feasible"] else " (no choice met every limit)") + ": "
                   + ", ".join(f"{k} {v}" for k, v in d["choices"].items()))
    return out


ADAPTATION_FORMATS: tuple[FileFormat, ...] = (
    FileFormat("aqos", "MPEG-21 AQoS (adaptation QoS of a stream)", (".aqos.xml",), _aqos,
               _load_aqos, _describe_aqos, _aqos_text),
    FileFormat("ued", "MPEG-21 usage environment (UED)", (".ued.xml",), _ued, _load_ued,
               _describe_ued, _ued_text),
    FileFormat("ucd", "MPEG-21 universal constraints (UCD)", (".ucd.xml",), _ucd, _load_ucd,
               _describe_ucd, _ucd_text),
    FileFormat("didl", "MPEG-21 Digital Item (DIDL)", (".didl.xml",), _didl, _load_didl,
               _describe_didl, _didl_text),
)
