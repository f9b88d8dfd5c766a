"""The adaptation engine's file formats: a stream's AQoS, usage environments and UCDs."""

from __future__ import annotations

from pathlib import Path

from facecast.codec.formats import FileFormat, dia_description


def _aqos(head: bytes) -> bool:
    return dia_description(head, "AdaptationQoSType")


def _ued(head: bytes) -> bool:
    return dia_description(head, "UsageEnvironmentType")


def _ucd(head: bytes) -> bool:
    return dia_description(head, "UCDType")


def _load_aqos(path: Path):
    from facecast.adaptation.decision import aqos_from_xml

    return aqos_from_xml(path.read_bytes(), path)


def _load_ued(path: Path):
    from facecast.adaptation.context import read_context

    return read_context(path)


def _load_ucd(path: Path):
    from facecast.adaptation.decision import ucd_from_xml

    return ucd_from_xml(path.read_bytes(), path)


# ---------------------------------------------------------------------------------- describing
def _describe_aqos(path: Path) -> list[str]:
    from facecast.adaptation.decision import LookUpTable, aqos_from_xml

    aqos = aqos_from_xml(path.read_bytes(), path)
    attrs = aqos.attributes
    out = [f"file:      {path}", "kind:      MPEG-21 AQoS (adaptation QoS of a stream)"]
    if attrs:
        out.append("stream:    " + ", ".join(f"{k} {v}" for k, v in attrs.items()))
    for kind in ("decision", "input", "output"):
        pins = [p for p in aqos.pins.values() if p.kind == kind]
        if pins:
            out.append(f"{kind} pins: {len(pins)}")
            out += [f"  {p.id:<22s} " + (" ".join(p.labels) if p.labels
                                          else " ".join(f"{v:g}" for v in p.values) or "-")
                    + (f" ({p.unit})" if p.unit else "") for p in pins]
    tables = [m for m in aqos.modules if isinstance(m, LookUpTable)]
    out.append(f"modules:   {len(aqos.modules)} ({len(tables)} look-up tables, "
               f"{len(aqos.modules) - len(tables)} stack functions)")
    return out


def _describe_ued(path: Path) -> list[str]:
    from facecast.adaptation.context import read_context
    from facecast.mpeg4.loa import REGIONS

    ctx = read_context(path)

    def rate(bits: float | None) -> str:
        return "unknown" if bits is None or bits == float("inf") else f"{bits:,.0f} bit/s"

    return [
        f"file:      {path}",
        "kind:      MPEG-21 usage environment (UED)",
        f"display:   {'x'.join(map(str, ctx.display)) if ctx.display else 'unknown'}"
        + (f" at {ctx.refresh_rate:g} Hz" if ctx.refresh_rate else ""),
        f"renders:   {' '.join(sorted(ctx.rendering)) or 'unknown (any)'}",
        f"decodes:   {', '.join(sorted(ctx.decoding)) or 'unknown'}",
        f"processing: class {ctx.processing_class} ("
        + ("no limit" if ctx.processing_budget == float("inf")
           else f"{ctx.processing_budget:,.0f} FAP values/s") + ")",
        "power:     " + ("batteries" + (f", {ctx.battery_seconds:g} s left"
                                         if ctx.battery_seconds is not None else "")
                          if ctx.running_on_batteries else "mains"),
        f"bandwidth: {rate(ctx.bandwidth)} available, capacity {rate(ctx.capacity)}",
        "interest:  " + (" ".join(REGIONS[r] for r in ctx.region_of_interest) or "-")
        + f", animation emphasis {ctx.animation_emphasis:g}",
    ]


def _describe_ucd(path: Path) -> list[str]:
    from facecast.adaptation.decision import ucd_from_xml

    ucd = ucd_from_xml(path.read_bytes(), path)
    out = [f"file:      {path}", "kind:      MPEG-21 universal constraints (UCD)",
           f"limits:    {len(ucd.limits)}"]
    out += [f"  {lim.name:<22s} {' '.join(lim.program)}" for lim in ucd.limits]
    out.append(f"goals:     {len(ucd.goals)}")
    out += [f"  {goal.sense:<22s} {' '.join(goal.program)}" for goal in ucd.goals]
    return out


ADAPTATION_FORMATS: tuple[FileFormat, ...] = (
    FileFormat("aqos", "MPEG-21 AQoS (adaptation QoS of a stream)", (".aqos.xml",), _aqos,
               _load_aqos, _describe_aqos),
    FileFormat("ued", "MPEG-21 usage environment (UED)", (".ued.xml",), _ued, _load_ued,
               _describe_ued),
    FileFormat("ucd", "MPEG-21 universal constraints (UCD)", (".ucd.xml",), _ucd, _load_ucd,
               _describe_ucd),
)
