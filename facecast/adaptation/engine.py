"""The MPEG-21 DIA adaptation engine: context -> decision -> XSLT on the gBSD -> gBSDtoBin.

The engine decodes no FAP value when the stream's AQoS is given (the encoder writes it beside
the stream); given none, it measures one on the stream, which decodes it once. It reads the
device's usage environment, lets the optimiser choose on the AQoS under the UCD, runs
the stylesheet the gBSD's first unit asks for with the decision as parameters, and rebuilds the
adapted bitstream from the transformed description and the original bytes. The adapted
stream's own gBSD is the transformed one with every unit moved to where gBSDtoBin put it.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources

from lxml import etree

from facecast.adaptation import decision as dec
from facecast.adaptation.context import DEFAULT_PROCESSING_CLASS, PROCESSING_BUDGETS, Context
from facecast.adaptation.gbsdtobin import GbsdToBinError, gbsd_to_bin, rebase, resolve_addresses
from facecast.adaptation.transform import package_stylesheet, run_stylesheet, user_stylesheet
from facecast.codec.gbsd import GBSD_NS, GBSD_NS_2003
from facecast.errors import FileLocatedError, OptionError
from facecast.mpeg4.loa import ADAPTABLE, LEVELS, REGIONS, level_index, region_number
from facecast.xml_safety import load_schema, parse_xml_bytes, schema_errors

#: The packaged stylesheet for each family of syntactical labels (prefix of the first unit's).
STYLESHEETS = {":FBA:Scalable:": "fba-scalable.xsl"}


class AdaptationError(FileLocatedError):
    """A stream, description or request the engine cannot adapt."""


class OverrideError(OptionError):
    """An explicit choice the stream cannot take: ``option`` is ``"loa"`` (the level of
    articulation) or ``"fps"`` (the frame rate)."""


class PlainStreamError(AdaptationError):
    """A plain (not scalable) stream given to the engine, which can only adapt the scalable
    layout by byte copying."""


@dataclass
class Adaptation:
    """The adapted stream, its gBSD and the decision that made it."""

    bitstream: bytes
    gbsd: bytes
    decision: dec.Decision
    aqos: dec.Aqos

    def summary(self) -> dict[str, str]:
        """The chosen level per region and frame rate, by name."""
        out = {REGIONS[r]: self.decision.label(self.aqos, f"LOA_{REGIONS[r]}")
               for r in ADAPTABLE if f"LOA_{REGIONS[r]}" in self.decision.values}
        if "FPS" in self.decision.values:
            out["fps"] = f"{self.decision.values['FPS']:g}"
        return out


def default_ucd() -> dec.Ucd:
    """The UCD shipped in facecast/schemas/ucd/default.xml."""
    item = resources.files("facecast.schemas").joinpath("ucd", "default.xml")
    return dec.ucd_from_xml(item.read_bytes(), "facecast/schemas/ucd/default.xml")


def unconstrained_context() -> Context:
    """A usage environment that limits nothing (any bandwidth and processing, no region of
    interest): adapted to it, a stream keeps everything its overrides do not take away."""
    return Context(name="unconstrained", display=None, rendering=frozenset(),
                   processing_class=DEFAULT_PROCESSING_CLASS,
                   processing_budget=PROCESSING_BUDGETS[DEFAULT_PROCESSING_CLASS],
                   running_on_batteries=False, battery_seconds=None, bandwidth=math.inf,
                   capacity=None, region_of_interest=(), animation_emphasis=1.0)


def context_inputs(context) -> dict[str, float]:
    """The AQoS input pins a usage environment binds (region weights from its ROI)."""
    from facecast.adaptation.aqos import ROI_WEIGHT

    inputs = dict(context.inputs())
    for r in ADAPTABLE:
        inputs[f"W_{REGIONS[r]}"] = ROI_WEIGHT if r in context.region_of_interest else 1.0
    return inputs


#: The frame rates an override may name by word: the FPS pin's labels.
FPS_WORDS = ("full", "half")


def parse_fps(text: str) -> float | str:
    """A frame rate override as given: 'full' or 'half' (the stream's rate or half of it), or
    a number of frames per second such as 12.5."""
    word = str(text).strip().lower()
    if word in FPS_WORDS:
        return word
    try:
        value = float(word)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise OverrideError("fps", f"expected {' or '.join(FPS_WORDS)}, or a frame rate above "
                            "0 such as 12.5", str(text))
    return value


def fixed_pins(aqos: dec.Aqos, loa: str | Mapping | None, fps: float | str | None
               ) -> dict[str, float]:
    """Decision pins held by explicit overrides (a level of articulation, a frame rate in
    frames/s or by the FPS pin's label: 'full', 'half')."""
    fixed: dict[str, float] = {}
    if loa is not None:
        items = {r: loa for r in ADAPTABLE} if isinstance(loa, str) else loa
        seen: dict[int, object] = {}
        for key, level in items.items():
            r = region_number(key)
            if r in seen:
                raise OverrideError("loa", f"the {REGIONS[r]} region is given twice "
                                    f"({seen[r]!r} and {key!r})")
            seen[r] = key
            if r not in ADAPTABLE:
                raise OverrideError("loa", f"the {REGIONS[r]} region is always sent and has "
                                    "no level to choose")
            pin = f"LOA_{REGIONS[r]}"
            if pin not in aqos.pins and not isinstance(loa, str):
                raise OverrideError("loa", "this stream's AQoS has no level to choose for "
                                    f"the {REGIONS[r]} region")
            if pin in aqos.pins:
                fixed[pin] = float(level_index(level))
    if fps is not None:
        pin = aqos.pins.get("FPS")
        rates = pin.values if pin else ()
        if isinstance(fps, str):
            word = parse_fps(fps)
            given = word if isinstance(word, str) else f"{word:g}"
            match = ([v for v, label in zip(rates, pin.labels, strict=True) if label == word]
                     if isinstance(word, str) and pin else
                     [v for v in rates if abs(v - float(word)) <= 1e-3 * max(1.0, v)])
        else:
            given = f"{fps:g}"
            match = [v for v in rates if abs(v - fps) <= 1e-3 * max(1.0, v)]
        if pin is None:
            raise OverrideError("fps", "this stream's AQoS has no frame rate to choose", given)
        if not match:
            words = f" ({' or '.join(pin.labels)})" if pin.labels else ""
            raise OverrideError("fps", "this stream can be sent at "
                                f"{' or '.join(f'{v:g}' for v in rates)} frames/s{words}", given)
        fixed["FPS"] = match[0]
    return fixed


def parse_loa(text: str) -> str | dict[str, str]:
    """A level of articulation, 'medium', or levels per region, 'jaw=high,eyes=low', as
    a level or a mapping."""
    text = text.strip()
    if "=" not in text:
        level_index(text)
        return text
    out = {}
    for part in text.split(","):
        key, sep, value = part.partition("=")
        if not sep or not key.strip() or not value.strip():
            raise OverrideError("loa", "expected REGION=LEVEL pairs separated by commas",
                                repr(text))
        number = region_number(key.strip())
        level_index(value.strip())
        if any(region_number(k) == number for k in out):
            raise OverrideError("loa", f"the {REGIONS[number]} region is given twice",
                                repr(text))
        out[key.strip()] = value.strip()
    return out


def _gbsd_doc(gbsd: bytes | etree._Element, path) -> etree._Element:
    if isinstance(gbsd, etree._Element):
        return gbsd
    tree = parse_xml_bytes(gbsd, path, AdaptationError, "a gBSD (MPEG-21 DIA) document")
    root = tree.getroot()
    if root.find(f".//{{{GBSD_NS}}}gBSDUnit") is not None:
        errors = schema_errors(load_schema("facecast.schemas", "gbsd.xsd"), root)
        if errors:
            line, message = errors[0]
            raise AdaptationError(f"not a valid gBSD: {message}", path, line)
    elif root.find(f".//{{{GBSD_NS_2003}}}gBSDUnit") is None:
        raise AdaptationError("not a gBSD: no gBSDUnit in either gBSD namespace", path,
                              root.sourceline)
    return root


def _stylesheet_for(doc: etree._Element, path) -> str:
    first = next((el for el in doc.iter(f"{{{GBSD_NS}}}gBSDUnit", f"{{{GBSD_NS_2003}}}gBSDUnit")),
                 None)
    label = first.get("syntacticalLabel", "") if first is not None else ""
    for prefix, name in STYLESHEETS.items():
        if label.startswith(prefix):
            return name
    if label.startswith(":FBA:"):
        raise PlainStreamError("this gBSD describes a plain FAP stream, whose arithmetic-coded "
                               "frames cannot lose FAPs or frames by byte copying: encode it "
                               "in the scalable layout to adapt it", path)
    raise AdaptationError(f"no packaged stylesheet adapts streams labelled {label!r} (pass "
                          "one explicitly)", path)


def adapt(data: bytes, gbsd: bytes | etree._Element, context, *,
          aqos: dec.Aqos | bytes | None = None, ucd: dec.Ucd | None = None,
          loa: str | Mapping | None = None, fps: float | str | None = None,
          stylesheet: str | os.PathLike | None = None, bitstream_uri: str | None = None,
          path: str | os.PathLike | None = None,
          gbsd_path: str | os.PathLike | None = None) -> Adaptation:
    """Adapt a described stream to a usage environment (a Context, profile name or UED)."""
    data = bytes(data)
    if isinstance(context, str | bytes | os.PathLike):
        from facecast.adaptation.context import read_context

        context = read_context(context)
    doc = _gbsd_doc(gbsd, gbsd_path)
    xslt = user_stylesheet(stylesheet) if stylesheet else package_stylesheet(
        _stylesheet_for(doc, gbsd_path))
    try:
        modes = set(doc.xpath("//@addressMode"))
        # an all-Absolute description needs no resolving (and no copy): the stylesheet copies
        resolved = doc if modes <= {"Absolute"} else resolve_addresses(doc, path=gbsd_path)
        if gbsd_to_bin(resolved, data, path=gbsd_path) != data:
            raise AdaptationError("the gBSD does not describe this bitstream (its units and "
                                  "parameters do not rebuild it byte for byte)", gbsd_path)
    except GbsdToBinError as exc:
        raise AdaptationError(f"the gBSD does not match the bitstream: {exc.message}",
                              exc.path or gbsd_path, exc.line) from None
    if aqos is None:
        from facecast.adaptation.aqos import compute_aqos

        aqos = compute_aqos(data, path)
    elif isinstance(aqos, bytes | bytearray):
        aqos = dec.aqos_from_xml(bytes(aqos))
    described = aqos.attributes.get("bytes")
    if described is not None and described.isdigit() and int(described) != len(data):
        raise AdaptationError(f"the AQoS describes a stream of {described} bytes and this one "
                              f"has {len(data)}: it belongs to another stream (or to this one "
                              "before it was adapted); pass the stream's own AQoS, or none to "
                              "measure it", path)
    choice = dec.decide(aqos, ucd or default_ucd(), context_inputs(context),
                        fixed_pins(aqos, loa, fps))
    params = {p.id: f"{choice.values[p.id]:g}" for p in aqos.decision_pins()}
    adapted = run_stylesheet(xslt, resolved, params, gbsd_path).getroot()
    try:
        out = gbsd_to_bin(adapted, data, path=gbsd_path)
    except GbsdToBinError as exc:
        raise AdaptationError(f"the adapted gBSD cannot be rebuilt: {exc.message}",
                              exc.path or gbsd_path, exc.line) from None
    try:
        rebase(adapted, path=gbsd_path)
    except GbsdToBinError as exc:
        raise AdaptationError(f"the adapted gBSD cannot be renumbered: {exc.message}",
                              exc.path or gbsd_path, exc.line) from None
    desc = adapted.find(f"{{{dec.DIA_NS}}}Description")
    if desc is not None and bitstream_uri:
        desc.set("bitstreamURI", bitstream_uri)
    elif desc is not None and "bitstreamURI" in desc.attrib:
        del desc.attrib["bitstreamURI"]
    text = etree.tostring(adapted, xml_declaration=True, encoding="UTF-8")
    return Adaptation(out, text, choice, aqos)


__all__ = ["FPS_WORDS", "Adaptation", "AdaptationError", "LEVELS", "OverrideError", "adapt",
           "context_inputs", "default_ucd", "fixed_pins", "parse_fps", "parse_loa", "rebase",
           "unconstrained_context"]
