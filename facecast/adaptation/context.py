"""The usage environment (MPEG-21 DIA UED) of a device, as the adaptation decision needs it.

A context is read from a UED document (facecast/schemas/ued.xsd, the subset of DIA that facecast
reads, plus the extensions of facecast-dia.xsd) or from one of the shipped device profiles
(facecast/schemas/ued/<name>.xml): the display, how the terminal renders a face and how much
animation it processes per second, its power, the network's bandwidth, and the user's emphasis
on animation and face regions of interest. ``Context.inputs()`` gives the values bound to the
AQoS input pins. See facecast/schemas/README.md, "Usage environment (UED) subset and device
profiles".
"""

from __future__ import annotations

import difflib
import math
import os
import threading
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path
from types import MappingProxyType

from lxml import etree

from facecast.errors import FacecastError, FileLocatedError, OptionError
from facecast.mpeg4.loa import REGIONS, region_number
from facecast.xml_safety import (
    error_summary,
    load_schema,
    parse_xml_bytes,
    schema_errors,
    xml_number,
)

__all__ = [
    "DIA_NS",
    "FACECAST_NS",
    "PROCESSING_BUDGETS",
    "PROFILES",
    "RENDERING_MODES",
    "Context",
    "ContextError",
    "UnknownProfileError",
    "context_from_xml",
    "profile_path",
    "read_context",
    "ued_schema",
]

DIA_NS = "urn:mpeg:mpeg21:2003:01-DIA-NS"
#: facecast's extensions of the UED (rendering modes, processing class, regions of interest).
FACECAST_NS = "urn:facecast:2026:dia-extensions"
MPEG7_NS = "urn:mpeg:mpeg7:schema:2001"
XSI_TYPE = "{http://www.w3.org/2001/XMLSchema-instance}type"
_NS = {"dia": DIA_NS, "facecast": FACECAST_NS, "mpeg7": MPEG7_NS}

#: The device profiles shipped in facecast/schemas/ued/.
PROFILES: tuple[str, ...] = ("pc", "laptop", "pda", "phone-svg", "thin-link")
#: How a terminal can show a face.
RENDERING_MODES: tuple[str, ...] = ("3d", "2d", "svg")
#: Processing class -> the decoding and animation a terminal manages, in FAP values per
#: second (the unit of the AQoS cost). A full 68-FAP stream at 25 fps is 1,700 values/s.
PROCESSING_BUDGETS: Mapping[int, float] = MappingProxyType(
    {1: 300.0, 2: 700.0, 3: 1200.0, 4: 2000.0, 5: math.inf})
#: The class of a terminal whose UED says nothing about processing.
DEFAULT_PROCESSING_CLASS = 5
#: Seconds a user waits for a Digital Item's face before the animation starts, when the UED
#: gives no facecast:StartupDelay.
DEFAULT_STARTUP_DELAY = 10.0
#: The face's size in pixels (its bounding box's diagonal shown across the display's shorter
#: side) when the display is unknown: the shorter side of a 4K display.
DEFAULT_FACE_PIXELS = 2160.0

_SCHEMA_PACKAGE = "facecast.schemas"
_SCHEMA_RESOURCE = "ued.xsd"
_PROFILE_FOLDER = "ued"
_WHAT = "a usage environment description (UED: dia:DIA with a dia:Description " \
        "xsi:type=\"UsageEnvironmentType\")"
# A compiled schema keeps the error log of its last validation: validate under a lock.
_VALIDATION_LOCK = threading.Lock()


class ContextError(FileLocatedError):
    """A usage environment that cannot be read: unknown profile, bad file, invalid UED."""


class UnknownProfileError(OptionError, ContextError):
    """A context named by a word that is no shipped profile (and no file): its source is the
    name the caller gave as ``context``, which a command words as its own option."""

    def __init__(self, name: str, reason: str) -> None:
        super().__init__("context", reason, name)


@dataclass(frozen=True)
class Context:
    """A device's usage environment, as the adaptation decision needs it."""

    name: str                        # profile name or file stem
    display: tuple[int, int] | None  # horizontal, vertical pixels
    rendering: frozenset[str]        # subset of {"3d", "2d", "svg"}; empty when unknown
    processing_class: int            # 1..5 (5 when the UED says nothing)
    processing_budget: float         # FAP values per second (inf for class 5)
    running_on_batteries: bool
    battery_seconds: float | None
    bandwidth: float                 # available bandwidth in bit/s (average; else
    #                                  minGuaranteed; else maxCapacity; else inf)
    capacity: float | None           # maxCapacity bit/s
    region_of_interest: tuple[int, ...]  # region numbers (loa.REGIONS keys), sorted
    animation_emphasis: float        # 0..1, default 1.0
    decoding: frozenset[str] = frozenset()  # Decoding Format names ("MPEG-4 FBA", "SVG")
    refresh_rate: float | None = None       # Hz, of the display mode read
    triangle_rate: float = math.inf         # triangles/s the face renderer draws (inf: no
    #                                         limit known)
    startup_delay: float = DEFAULT_STARTUP_DELAY  # s the user waits for the face to arrive

    def __post_init__(self) -> None:
        problems = []
        if self.processing_class not in PROCESSING_BUDGETS:
            problems.append(f"processing_class must be 1..5, not {self.processing_class!r}")
        if not self.rendering <= frozenset(RENDERING_MODES):
            problems.append(f"rendering must be a subset of {set(RENDERING_MODES)}")
        if not (self.processing_budget >= 0):
            problems.append("processing_budget must be >= 0")
        if not (self.bandwidth >= 0):
            problems.append("bandwidth must be >= 0")
        if not (self.triangle_rate > 0):
            problems.append("triangle_rate must be > 0")
        if not (0 < self.startup_delay < math.inf):
            problems.append("startup_delay must be a finite number of seconds > 0")
        if not (0.0 <= self.animation_emphasis <= 1.0):
            problems.append("animation_emphasis must lie in 0..1")
        if self.display is not None and not (len(self.display) == 2
                                             and all(v > 0 for v in self.display)):
            problems.append("display must be (horizontal, vertical) positive pixels or None")
        if (list(self.region_of_interest) != sorted(set(self.region_of_interest))
                or not set(self.region_of_interest) <= set(REGIONS)):
            problems.append("region_of_interest must be sorted, distinct loa.REGIONS numbers")
        if problems:
            raise ContextError(f"invalid context {self.name!r}: " + "; ".join(problems))

    def inputs(self) -> dict[str, float]:
        """The values bound to AQoS input pins (unknown limits are inf, flags 1.0 or 0.0).

        BANDWIDTH, CAPACITY (bit/s); PROCESSING_CLASS, PROCESSING_BUDGET (FAP values/s);
        ANIMATION_EMPHASIS (0..1); DISPLAY_WIDTH, DISPLAY_HEIGHT, DISPLAY_PIXELS; BATTERY
        (1.0 when running on batteries); BATTERY_SECONDS (inf unless on batteries with a known
        time); RENDER_3D, RENDER_2D, RENDER_SVG (1.0 when the mode is listed, or when the UED
        lists none); ROI_<REGION> for every loa.REGIONS name (1.0 when in the region of
        interest); TRIANGLE_RATE (triangles/s, the rendering budget), FACE_PIXELS (the face's
        size on the display: the display's shorter side, DEFAULT_FACE_PIXELS when unknown),
        STARTUP_DELAY (s).
        """
        width, height = (float(v) for v in self.display) if self.display else (math.inf,
                                                                                math.inf)
        on_batteries = self.running_on_batteries
        values = {
            "BANDWIDTH": float(self.bandwidth),
            "CAPACITY": math.inf if self.capacity is None else float(self.capacity),
            "PROCESSING_CLASS": float(self.processing_class),
            "PROCESSING_BUDGET": float(self.processing_budget),
            "ANIMATION_EMPHASIS": float(self.animation_emphasis),
            "DISPLAY_WIDTH": width,
            "DISPLAY_HEIGHT": height,
            "DISPLAY_PIXELS": width * height,
            "BATTERY": 1.0 if on_batteries else 0.0,
            "BATTERY_SECONDS": (float(self.battery_seconds)
                                if on_batteries and self.battery_seconds is not None
                                else math.inf),
        }
        values["TRIANGLE_RATE"] = float(self.triangle_rate)
        values["FACE_PIXELS"] = (float(min(self.display)) if self.display
                                 else DEFAULT_FACE_PIXELS)
        values["STARTUP_DELAY"] = float(self.startup_delay)
        for mode in RENDERING_MODES:
            values[f"RENDER_{mode.upper()}"] = (
                1.0 if not self.rendering or mode in self.rendering else 0.0)
        for number, region in REGIONS.items():
            values[f"ROI_{region.upper()}"] = 1.0 if number in self.region_of_interest else 0.0
        return values


# ---------------------------------------------------------------------------------------------
# loading


def ued_schema() -> etree.XMLSchema:
    """The compiled ued.xsd (compiled once per thread; validate through
    ``context_from_xml``)."""
    return load_schema(_SCHEMA_PACKAGE, _SCHEMA_RESOURCE)


def profile_path(name: str) -> Traversable:
    """The shipped UED of a device profile (package data, never a file from the cwd)."""
    if name not in PROFILES:
        raise _unknown_profile(name)
    return resources.files(_SCHEMA_PACKAGE).joinpath(_PROFILE_FOLDER, f"{name}.xml")


def _unknown_profile(name: object, also: str = "") -> UnknownProfileError:
    message = "unknown device profile"
    close = difflib.get_close_matches(str(name).lower(), PROFILES, n=1)
    if close:
        message += f" (did you mean {close[0]!r}?)"
    return UnknownProfileError(str(name), message + f"{also}: the known profiles are "
                               f"{', '.join(PROFILES)}; otherwise give the path of a UED file")


def read_context(source: str | os.PathLike | bytes) -> Context:
    """The context of a profile name (PROFILES), a path to a UED file, or the UED bytes."""
    if isinstance(source, bytes | bytearray | memoryview):
        return context_from_xml(bytes(source))
    if isinstance(source, str) and source in PROFILES:
        item = profile_path(source)
        return context_from_xml(item.read_bytes(), path=str(item), name=source)
    if not isinstance(source, str | os.PathLike):
        raise ContextError(f"expected a profile name ({', '.join(PROFILES)}), the path of a UED "
                           f"file or the UED bytes, not {type(source).__name__}")
    path = Path(os.fsdecode(os.fspath(source)))
    if isinstance(source, str) and _looks_like_a_name(source) and not path.exists():
        raise _unknown_profile(source, f" and there is no file {source!r}")
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise ContextError("no such UED file", path) from None
    except IsADirectoryError:
        raise ContextError("is a directory, not a UED file", path) from None
    except OSError as exc:
        raise ContextError(f"cannot read the UED file ({exc.strerror or exc})", path) from None
    return context_from_xml(data, path=path, name=path.stem)


def _looks_like_a_name(text: str) -> bool:
    """A bare word (no folder, no suffix): meant as a profile name rather than a file."""
    return not any(sep and sep in text for sep in (os.sep, os.altsep, "/", "."))


def context_from_xml(data: bytes, path: str | os.PathLike | None = None,
                     name: str | None = None) -> Context:
    """The context a UED document describes (hardened parse, ued.xsd, then the values)."""
    if name is None:
        name = Path(os.fspath(path)).stem if path is not None else "ued"
    tree = parse_xml_bytes(data, path, ContextError, _WHAT)
    root = tree.getroot()
    _check_is_ued(root, path)
    _validate(tree, path)
    return _Reader(root, path).context(name)


# ---------------------------------------------------------------------------------------------
# checks


def _xsi_type(element: etree._Element) -> tuple[str | None, str] | None:
    """The (namespace, local name) of an element's xsi:type, or None without one."""
    value = element.get(XSI_TYPE)
    if value is None:
        return None
    value = value.strip()
    prefix, _, local = value.rpartition(":")
    return element.nsmap.get(prefix or None), local


def _check_is_ued(root: etree._Element, path: str | os.PathLike | None) -> None:
    """Refuse, by name, a document that is not a UED (a gBSD, a face definition, ...)."""
    qname = etree.QName(root)
    if qname.namespace != DIA_NS or qname.localname != "DIA":
        where = f" in namespace {qname.namespace}" if qname.namespace else " (no namespace)"
        raise ContextError(f"not a usage environment description: the root element is "
                           f"<{qname.localname}>{where}; expected {_WHAT}", path,
                           root.sourceline)
    descriptions = root.findall(f"{{{DIA_NS}}}Description")
    if not descriptions:
        raise ContextError(f"not a usage environment description: dia:DIA holds no "
                           f"dia:Description; expected {_WHAT}", path, root.sourceline)
    for description in descriptions:
        if _xsi_type(description) != (DIA_NS, "UsageEnvironmentType"):
            found = description.get(XSI_TYPE)
            kind = f"xsi:type {found.strip()!r}" if found is not None else "no xsi:type"
            raise ContextError(f"not a usage environment description: this dia:Description "
                               f"has {kind}; expected xsi:type=\"UsageEnvironmentType\" (in "
                               f"the DIA namespace {DIA_NS})", path, description.sourceline)


def _hint(message: str) -> str:
    """A schema message with the allowed values where libxml2's own list was lost."""
    if "[facet 'enumeration']" in message:
        message = message.replace(" is not an element of the set .", " is not allowed")
        if "RegionOfInterest" in message:
            message += f": use face region names ({', '.join(REGIONS.values())})"
        elif "renderingModes" in message:
            message += f": use rendering modes ({', '.join(RENDERING_MODES)})"
    if "does not resolve to a type definition" in message:
        message += " (facecast knows the UED types of facecast/schemas/ued.xsd)"
    for type_name, meaning in _TYPE_HINTS.items():
        if f"type '{type_name}'" in message:
            message += f" ({meaning})"
    return message


#: facecast's extension elements of the UED, all read in the user's presentation preferences.
_EXTENSION_ELEMENTS = ("RegionOfInterest", "StartupDelay")

_TYPE_HINTS = {
    "BitRateType": "a bit rate in bit/s: a non-negative integer",
    "ZeroToOneType": "a number from 0 to 1",
    "NonNegativeFiniteType": "a finite number >= 0",
    "PositiveFiniteType": "a finite number > 0",
    "ProcessingClassType": "a processing class 1..5",
}
# Follow-up messages libxml2 gives on the line of an error already reported.
_CONSEQUENCES = ("is not a valid value of the list type", "The type definition is abstract")


def _validate(tree: etree._ElementTree, path: str | os.PathLike | None) -> None:
    """Raise ContextError at the first violation of ued.xsd, listing the first few."""
    with _VALIDATION_LOCK:
        errors = schema_errors(ued_schema(), tree)
    if not errors:
        return
    reported: set[int | None] = set()
    kept = []
    for ln, msg in errors:
        if ln in reported and any(text in msg for text in _CONSEQUENCES):
            continue
        reported.add(ln)
        kept.append((ln, msg))
    message = error_summary(kept, "invalid usage environment description (ued.xsd): ", _hint)
    raise ContextError(message, path, kept[0][0])


# ---------------------------------------------------------------------------------------------
# reading (the tree is valid against ued.xsd: every value read is well typed)


def _bool(text: str | None) -> bool:
    return text is not None and text.strip() in ("true", "1")


def _number(element: etree._Element, attribute: str, path) -> float | None:
    return xml_number(element, attribute, path, ContextError)


class _Reader:
    """Reads the values of a schema-valid UED: the first Terminal, Network and User."""

    def __init__(self, root: etree._Element, path: str | os.PathLike | None) -> None:
        self.root = root
        self.path = path

    def _error(self, message: str, element: etree._Element) -> ContextError:
        return ContextError(message, self.path, element.sourceline)

    def _first(self, property_type: str, child: str) -> etree._Element | None:
        for prop in self.root.xpath("dia:Description/dia:UsageEnvironmentProperty",
                                    namespaces=_NS):
            if _xsi_type(prop) == (DIA_NS, property_type):
                found = prop.xpath(f"dia:{child}", namespaces=_NS)
                if found:
                    return found[0]
        return None

    @staticmethod
    def _typed(parent: etree._Element | None, child: str, namespace: str, type_name: str
               ) -> list[etree._Element]:
        if parent is None:
            return []
        return [el for el in parent.xpath(f"dia:{child}", namespaces=_NS)
                if _xsi_type(el) == (namespace, type_name)]

    def context(self, name: str) -> Context:
        self._check_extension_elements()
        terminal = self._first("TerminalsType", "Terminal")
        display, refresh_rate = self._display(terminal)
        rendering, processing_class, triangle_rate = self._rendering(terminal)
        on_batteries, battery_seconds = self._power(terminal)
        bandwidth, capacity = self._network(self._first("NetworksType", "Network"))
        user = self._first("UsersType", "User")
        emphasis, roi = self._user(user)
        return Context(
            name=name, display=display, rendering=rendering,
            processing_class=processing_class,
            processing_budget=PROCESSING_BUDGETS[processing_class],
            running_on_batteries=on_batteries, battery_seconds=battery_seconds,
            bandwidth=bandwidth, capacity=capacity, region_of_interest=roi,
            animation_emphasis=emphasis, decoding=self._decoding(terminal),
            refresh_rate=refresh_rate, triangle_rate=triangle_rate,
            startup_delay=self._startup_delay(user))

    def _check_extension_elements(self) -> None:
        """facecast elements only where they are read (a misplaced one would be ignored)."""
        for element in self.root.iter(f"{{{FACECAST_NS}}}*"):
            local = etree.QName(element).localname
            if local not in _EXTENSION_ELEMENTS:
                raise self._error(f"unknown facecast extension element facecast:{local} "
                                  f"(namespace {FACECAST_NS}): the elements are "
                                  + ", ".join(f"facecast:{e}" for e in _EXTENSION_ELEMENTS),
                                  element)
            parent = element.getparent()
            in_preferences = (
                parent.tag == f"{{{DIA_NS}}}UserCharacteristic"
                and _xsi_type(parent) == (DIA_NS, "PresentationPreferencesType")
            ) or parent.tag == f"{{{DIA_NS}}}GraphicsPresentationPreferences"
            if not in_preferences:
                raise self._error(f"facecast:{local} belongs in a dia:UserCharacteristic "
                                  "xsi:type=\"PresentationPreferencesType\" or its "
                                  "dia:GraphicsPresentationPreferences", element)

    def _display(self, terminal: etree._Element | None
                 ) -> tuple[tuple[int, int] | None, float | None]:
        candidates = [
            capability
            for displays in self._typed(terminal, "TerminalCapability", DIA_NS, "DisplaysType")
            for capability in displays.xpath("dia:Display/dia:DisplayCapability"
                                             "[dia:Mode/dia:Resolution]", namespaces=_NS)]
        if not candidates:
            return None, None
        active = [c for c in candidates if _bool(c.get("activeDisplay"))]
        capability = (active or candidates)[0]
        mode = capability.xpath("dia:Mode[dia:Resolution]", namespaces=_NS)[0]
        resolution = mode.xpath("dia:Resolution", namespaces=_NS)[0]
        size = (int(resolution.get("horizontal")), int(resolution.get("vertical")))
        return size, _number(mode, "refreshRate", self.path)

    def _rendering(self, terminal: etree._Element | None
                   ) -> tuple[frozenset[str], int, float]:
        capabilities = self._typed(terminal, "TerminalCapability", FACECAST_NS,
                                   "FaceRenderingType")
        if len(capabilities) > 1:
            raise self._error("a Terminal may hold one TerminalCapability xsi:type="
                              "\"facecast:FaceRenderingType\", not several", capabilities[1])
        if not capabilities:
            return frozenset(), DEFAULT_PROCESSING_CLASS, math.inf
        capability = capabilities[0]
        modes = frozenset((capability.get("renderingModes") or "").split())
        level = capability.get("processingClass")
        rate = _number(capability, "triangleRate", self.path)
        return (modes, int(level) if level is not None else DEFAULT_PROCESSING_CLASS,
                math.inf if rate is None else rate)

    def _startup_delay(self, user: etree._Element | None) -> float:
        """facecast:StartupDelay of the user's presentation preferences (the first)."""
        for p in self._typed(user, "UserCharacteristic", DIA_NS, "PresentationPreferencesType"):
            found = p.xpath("facecast:StartupDelay | dia:GraphicsPresentationPreferences"
                            "/facecast:StartupDelay", namespaces=_NS)
            if found:
                return xml_number(found[0], None, self.path, ContextError)
        return DEFAULT_STARTUP_DELAY

    def _power(self, terminal: etree._Element | None) -> tuple[bool, float | None]:
        power = self._typed(terminal, "TerminalCapability", DIA_NS, "PowerCharacteristicsType")
        if not power:
            return False, None
        return (_bool(power[0].get("runningOnBatteries")),
                _number(power[0], "batteryTimeRemaining", self.path))

    def _decoding(self, terminal: etree._Element | None) -> frozenset[str]:
        names = set()
        for codecs in self._typed(terminal, "TerminalCapability", DIA_NS,
                                  "CodecCapabilitiesType"):
            for fmt in codecs.xpath("dia:Decoding/dia:Format", namespaces=_NS):
                labels = fmt.xpath("mpeg7:Name", namespaces=_NS)
                text = (labels[0].xpath("string()") if labels
                        else "".join(fmt.xpath("text()")))
                text = " ".join(text.split()) or (fmt.get("href") or "").strip()
                if text:
                    names.add(text)
        return frozenset(names)

    def _network(self, network: etree._Element | None) -> tuple[float, float | None]:
        capability = self._typed(network, "NetworkCharacteristic", DIA_NS,
                                 "NetworkCapabilityType")
        condition = self._typed(network, "NetworkCharacteristic", DIA_NS,
                                "NetworkConditionType")
        max_capacity = min_guaranteed = None
        if capability:
            max_capacity = _number(capability[0], "maxCapacity", self.path)
            min_guaranteed = _number(capability[0], "minGuaranteed", self.path)
            if (max_capacity is not None and min_guaranteed is not None
                    and min_guaranteed > max_capacity):
                raise self._error(f"minGuaranteed ({min_guaranteed:g} bit/s) exceeds "
                                  f"maxCapacity ({max_capacity:g} bit/s)", capability[0])
        average = None
        available = condition[0].xpath("dia:AvailableBandwidth", namespaces=_NS) if condition \
            else []
        if available:
            element = available[0]
            average = _number(element, "average", self.path)
            low = _number(element, "minimum", self.path)
            high = _number(element, "maximum", self.path)
            figures = [(label, value) for label, value in
                       (("minimum", low), ("average", average), ("maximum", high))
                       if value is not None]
            for (label_a, a), (label_b, b) in zip(figures, figures[1:], strict=False):
                if a > b:
                    raise self._error(f"AvailableBandwidth {label_a} ({a:g} bit/s) exceeds its "
                                      f"{label_b} ({b:g} bit/s)", element)
            if max_capacity is not None and figures and figures[-1][1] > max_capacity:
                label, value = figures[-1]
                raise self._error(f"AvailableBandwidth {label} ({value:g} bit/s) exceeds the "
                                  f"network's maxCapacity ({max_capacity:g} bit/s)", element)
        for value in (average, min_guaranteed, max_capacity):
            if value is not None:
                return value, max_capacity
        return math.inf, max_capacity

    def _user(self, user: etree._Element | None) -> tuple[float, tuple[int, ...]]:
        preferences = self._typed(user, "UserCharacteristic", DIA_NS,
                                  "PresentationPreferencesType")
        emphasis = 1.0
        graphics = [g for p in preferences
                    for g in p.xpath("dia:GraphicsPresentationPreferences", namespaces=_NS)]
        for element in graphics:
            found = element.xpath("dia:AnimationEmphasis", namespaces=_NS)
            if found:
                emphasis = xml_number(found[0], None, self.path, ContextError)
                break
        regions: set[int] = set()
        for p in preferences:
            for element in p.xpath("facecast:RegionOfInterest | dia:GraphicsPresentationPreferences"
                                   "/facecast:RegionOfInterest", namespaces=_NS):
                for label in element.text.split():
                    try:
                        regions.add(region_number(label))
                    except FacecastError:  # the XSD lists the names: out of step with loa
                        raise self._error(f"unknown face region {label!r}: use "
                                          f"{', '.join(REGIONS.values())}", element) from None
        return emphasis, tuple(sorted(regions))
