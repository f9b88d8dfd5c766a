"""The adaptation decision: AQoS (pins, look-up tables, stack functions), UCD and the optimiser.

Nothing here knows about faces. An AQoS description declares IOPins: *decision* pins with the
discrete values the adaptation may choose (a level of articulation per region, a temporal
level, later a mesh level), *input* pins bound from the usage environment (bandwidth,
processing budget, region weights) and *output* pins computed by modules. A ``LookUpTable``
maps its axes (decision pins) to one or more outputs; a ``StackFunction`` computes an output
from a reverse-Polish program over pins and earlier outputs. A UCD holds limit constraints
(programs that must be true) and optimisation constraints (maximise or minimise, in order:
the later ones break ties). The optimiser enumerates every combination of decision values,
evaluates all modules on all combinations at once (numpy arrays), drops the combinations that
break a limit, and picks the best; remaining ties go to the combination that comes first in
enumeration order, which lists the largest value of every decision pin first. Adding an
adaptation variable is adding a pin, a table and a term: data, not code.

XML (see facecast/schemas/README.md, "AQoS and UCD"): ``dia:DIA/dia:Description`` with
``xsi:type`` ``AdaptationQoSType`` or ``UCDType``, validated against facecast/schemas/aqos.xsd.
"""

from __future__ import annotations

import itertools
import math
import os
import re
from dataclasses import dataclass, field

import numpy as np
from lxml import etree

from facecast.errors import FileLocatedError
from facecast.xml_safety import load_schema, parse_xml_bytes, schema_errors, xml_number

DIA_NS = "urn:mpeg:mpeg21:2003:01-DIA-NS"
XSI_NS = "http://www.w3.org/2001/XMLSchema-instance"
_NSMAP = {"dia": DIA_NS, "xsi": XSI_NS}
_D = f"{{{DIA_NS}}}"

_BINARY = {
    "add": np.add, "sub": np.subtract, "mul": np.multiply, "div": np.divide,
    "min": np.minimum, "max": np.maximum, "lt": np.less, "le": np.less_equal,
    "gt": np.greater, "ge": np.greater_equal, "eq": np.equal, "ne": np.not_equal,
    "and": np.logical_and, "or": np.logical_or, "pow": np.power,
}
_UNARY = {"neg": np.negative, "not": np.logical_not, "abs": np.abs, "log2": np.log2}
#: The most combinations of decision values the optimiser enumerates.
MAX_CANDIDATES = 1_000_000
#: Operators of the stack functions (reverse Polish): binary ones pop b then a and push a op b.
OPERATORS = tuple(_BINARY) + tuple(_UNARY)


class DecisionError(FileLocatedError):
    """An AQoS or UCD description that cannot be read or evaluated."""


@dataclass(frozen=True)
class Pin:
    """An IOPin: a decision variable (with its values), an input or an output."""

    id: str
    kind: str  # "decision", "input" or "output"
    values: tuple[float, ...] = ()
    labels: tuple[str, ...] = ()
    unit: str = ""

    def label(self, value: float) -> str:
        """The name of a decision value (its number when it has no label)."""
        if self.labels and value in self.values:
            return self.labels[self.values.index(value)]
        return f"{value:g}"


@dataclass(frozen=True)
class LookUpTable:
    """Outputs tabulated over decision pins: contents[output] has one axis per pin."""

    id: str
    axes: tuple[str, ...]
    contents: dict[str, np.ndarray]


@dataclass(frozen=True)
class StackFunction:
    """An output computed by a reverse-Polish program over pins and earlier outputs."""

    output: str
    program: tuple[str, ...]


@dataclass
class Aqos:
    """An AQoS description: pins and modules, evaluated in document order."""

    pins: dict[str, Pin]
    modules: list[LookUpTable | StackFunction]
    attributes: dict[str, str] = field(default_factory=dict)

    def decision_pins(self) -> list[Pin]:
        """The decision pins, in document order."""
        return [p for p in self.pins.values() if p.kind == "decision"]


@dataclass(frozen=True)
class Limit:
    """A limit constraint: a program that must evaluate to true."""

    name: str
    program: tuple[str, ...]


@dataclass(frozen=True)
class Goal:
    """An optimisation constraint."""

    sense: str  # "maximize" or "minimize"
    program: tuple[str, ...]


@dataclass
class Ucd:
    """Universal constraints: limits, then optimisation goals (later ones break ties)."""

    limits: list[Limit]
    goals: list[Goal]


@dataclass
class Decision:
    """The optimiser's choice, its outputs and the record of what it rejected."""

    values: dict[str, float]
    outputs: dict[str, float]
    feasible: bool
    explanation: list[str]

    def label(self, aqos: Aqos, pin: str) -> str:
        """The chosen value of a decision pin by name."""
        return aqos.pins[pin].label(self.values[pin])


# ---------------------------------------------------------------------- evaluation
def _run(program: tuple[str, ...], env: dict[str, np.ndarray], where: str) -> np.ndarray:
    stack: list[np.ndarray] = []
    with np.errstate(divide="ignore", invalid="ignore"):
        for token in program:
            if token in _BINARY:
                if len(stack) < 2:
                    raise DecisionError(f"{where}: '{token}' needs two operands")
                b = stack.pop()
                a = stack.pop()
                stack.append(_BINARY[token](a, b))
            elif token in _UNARY:
                if not stack:
                    raise DecisionError(f"{where}: '{token}' needs an operand")
                stack.append(_UNARY[token](stack.pop()))
            elif token in env:
                stack.append(env[token])
            else:
                try:
                    stack.append(np.float64(float(token)))
                except ValueError:
                    raise DecisionError(f"{where}: unknown pin or operator {token!r}") from None
    if len(stack) != 1:
        raise DecisionError(f"{where}: the program leaves {len(stack)} values, not one")
    return stack[0]


def evaluate(aqos: Aqos, inputs: dict[str, float],
             fixed: dict[str, float] | None = None) -> tuple[dict[str, np.ndarray], int]:
    """Every pin's value over every combination of the decision values (fixed pins held)."""
    fixed = fixed or {}
    pins = aqos.decision_pins()
    unknown = sorted(set(fixed) - {p.id for p in pins})
    if unknown:
        raise DecisionError(f"no decision pin {', '.join(unknown)} in this AQoS")
    count = 1
    for p in pins:
        count *= 1 if p.id in fixed else len(p.values)
        if count > MAX_CANDIDATES:
            raise DecisionError(f"the AQoS's decision pins make more than {MAX_CANDIDATES:,} "
                                "candidates")
    axes = []
    for p in pins:
        if p.id in fixed:
            if fixed[p.id] not in p.values:
                raise DecisionError(f"{p.id}: {fixed[p.id]:g} is not one of its values "
                                    f"({', '.join(p.label(v) for v in p.values)})")
            axes.append([p.values.index(fixed[p.id])])
        else:  # the largest value first: ties then go to the richest combination
            axes.append(sorted(range(len(p.values)), key=lambda i, p=p: -p.values[i]))
    combos = np.array(list(itertools.product(*axes)), dtype=np.int64).reshape(-1, len(pins))
    env: dict[str, np.ndarray] = {}
    index: dict[str, np.ndarray] = {}
    for j, p in enumerate(pins):
        index[p.id] = combos[:, j]
        env[p.id] = np.asarray(p.values, dtype=np.float64)[combos[:, j]]
    for p in aqos.pins.values():
        if p.kind == "input":
            if p.id not in inputs:
                raise DecisionError(f"the context gives no value for the input pin {p.id}")
            env[p.id] = np.full(len(combos), float(inputs[p.id]))
    for m in aqos.modules:
        if isinstance(m, LookUpTable):
            at = tuple(index[a] for a in m.axes)
            for out, table in m.contents.items():
                env[out] = table[at]
        else:
            env[m.output] = np.broadcast_to(
                _run(m.program, env, f"stack function of {m.output}"), (len(combos),)).copy()
    return env, len(combos)


def value_classes(aqos: Aqos, ucd: Ucd | None = None) -> dict[str, tuple[int, ...]]:
    """For each decision pin, the class of each of its values: the index of the first value
    that every look-up table over the pin holds the same contents at. Values of one class
    change nothing between them (a level that adds no layer this stream carries). A pin that
    a stack function (or a UCD program) reads has every value in a class of its own."""
    read = {t for m in aqos.modules if isinstance(m, StackFunction) for t in m.program}
    if ucd is not None:
        read |= {t for c in [*ucd.limits, *ucd.goals] for t in c.program}
    out: dict[str, tuple[int, ...]] = {}
    for p in aqos.decision_pins():
        count = len(p.values)
        if p.id in read:
            out[p.id] = tuple(range(count))
            continue
        slices = [(m.axes.index(p.id), t) for m in aqos.modules
                  if isinstance(m, LookUpTable) and p.id in m.axes for t in m.contents.values()]
        classes: list[int] = []
        for i in range(count):
            classes.append(next(j for j in range(i + 1) if all(
                np.array_equal(np.take(t, i, axis=a), np.take(t, j, axis=a), equal_nan=True)
                for a, t in slices)))
        out[p.id] = tuple(classes)
    return out


def inert_pins(aqos: Aqos, ucd: Ucd | None = None) -> list[str]:
    """The decision pins whose value changes nothing: every value in one class
    (``value_classes``), such as the level of a region whose layers are empty in this
    stream."""
    return [pin for pin, classes in value_classes(aqos, ucd).items() if len(set(classes)) == 1]


_COMPARISONS = {"le": "<=", "lt": "<", "ge": ">=", "gt": ">", "eq": "==", "ne": "!="}


def _amount(value: float, unit: str) -> str:
    """A limit's value for a reader: 1,200 bit/s; unlimited for infinity."""
    if math.isinf(value):
        return "unlimited" if value > 0 else "-inf"
    text = f"{value:,.0f}" if value == round(value) and abs(value) < 1e15 else f"{value:,.4g}"
    return f"{text} {unit}".rstrip()


def _limit_text(lim: Limit, aqos: Aqos, inputs: dict[str, float]) -> str:
    """'BITRATE <= BANDWIDTH; BANDWIDTH = 1,200 bit/s': the constraint and the values the
    context binds in it (an input takes the unit of the pins it is compared with)."""
    prog = lim.program
    if len(prog) == 3 and prog[2] in _COMPARISONS:
        expression = f"{prog[0]} {_COMPARISONS[prog[2]]} {prog[1]}"
    else:
        expression = " ".join(prog)
    pins = [aqos.pins[t] for t in dict.fromkeys(prog) if t in aqos.pins]
    unit = next((p.unit for p in pins if p.unit), "")
    bound = [f"{p.id} = {_amount(float(inputs[p.id]), p.unit or unit)}" for p in pins
             if p.kind == "input" and p.id in inputs]
    return "; ".join([expression, *bound])


def decide(aqos: Aqos, ucd: Ucd, inputs: dict[str, float],
           fixed: dict[str, float] | None = None, explain_limit: int = 20) -> Decision:
    """The best feasible combination of decision values, with the reasons for the others.

    The explanation names each limit with the values the context binds in it, and lists the
    rejected candidates that rank above the choice once each, leaving out the decision pins
    that change nothing in this stream (``inert_pins``)."""
    env, n = evaluate(aqos, inputs, fixed)
    ok = np.ones(n, dtype=bool)
    broken: list[np.ndarray] = []
    for lim in ucd.limits:
        value = np.broadcast_to(np.asarray(_run(lim.program, env, f"limit {lim.name}"),
                                           dtype=np.float64), (n,))
        holds = ~np.isnan(value) & (value != 0)  # NaN (0/0, inf - inf) never meets a limit
        broken.append(~holds)
        ok &= holds
    keys = []
    for g in ucd.goals:
        v = np.broadcast_to(_run(g.program, env, "optimisation goal"), (n,)).astype(float)
        v = np.where(np.isnan(v), -np.inf if g.sense == "maximize" else np.inf, v)
        keys.append(-v if g.sense == "maximize" else v)
    order = np.lexsort(tuple(reversed(keys + [np.arange(n)]))) if keys else np.arange(n)
    pins = aqos.decision_pins()
    outputs = [p.id for p in aqos.pins.values() if p.kind == "output"]

    classes = value_classes(aqos, ucd)
    inert = {p.id for p in pins if len(set(classes[p.id])) == 1 and p.id not in (fixed or {})}

    def outs(k: int) -> str:
        return ", ".join(f"{o}={float(env[o][k]):.4g}" + (f" {aqos.pins[o].unit}"
                                                          if aqos.pins[o].unit else "")
                         for o in outputs)

    def describe(k: int) -> str:
        chosen = ", ".join(f"{p.id}={p.label(float(env[p.id][k]))}" for p in pins)
        return f"{chosen} ({outs(k)})"

    def describe_group(members: list[int]) -> str:
        """The pins of candidates that differ only in values of one class: a|b."""
        chosen = []
        for p in pins:
            if p.id in inert:
                continue
            seen = dict.fromkeys(p.label(float(env[p.id][k])) for k in members)
            chosen.append(f"{p.id}={'|'.join(seen)}")
        return f"{', '.join(chosen)} ({outs(members[0])})"

    feasible = bool(ok.any())
    lines: list[str] = []
    if feasible:
        best = int(order[ok[order]][0])
    else:  # the lowest point: the smallest value of every decision pin
        best = int(np.lexsort(tuple(env[p.id] for p in reversed(pins)))[0])
        lines.append("no combination meets every limit: falling back to the lowest point")
    rank = int(np.flatnonzero(order == best)[0])
    better = [int(k) for k in order[:rank] if not ok[k]]
    lines.append(f"{n} candidates, {int(ok.sum())} feasible; chosen: {describe(best)}")
    for lim, bad in zip(ucd.limits, broken, strict=True):
        lines.append(f"limit {lim.name}: {_limit_text(lim, aqos, inputs)}; rejects "
                     f"{int(bad.sum())} candidates")
    if inert:
        names = [p.id for p in pins if p.id in inert]
        lines.append(f"{', '.join(names)} change{'s' if len(names) == 1 else ''} nothing in "
                     "this stream (the same contents at every value): left out below")
    if better:
        # one line per group of candidates that change nothing between them, in rank order
        groups: dict[tuple, list[int]] = {}
        for k in better:  # candidates whose values differ only within their classes
            key = tuple(classes[p.id][p.values.index(float(env[p.id][k]))] for p in pins)
            groups.setdefault(key, []).append(k)
        kinds = (f", in {len(groups)} groups; a|b: values that change nothing between them"
                 if len(groups) < len(better) else "")
        lines.append(f"rejected candidates that rank above the choice ({len(better)}{kinds}):")
        for members in list(groups.values())[:explain_limit]:
            k = members[0]
            why = [lim.name for lim, bad in zip(ucd.limits, broken, strict=True) if bad[k]]
            times = f" (x{len(members)})" if len(members) > 1 else ""
            lines.append(f"  {describe_group(members)}{times}: breaks {', '.join(why)}")
        if len(groups) > explain_limit:
            lines.append(f"  ... and {len(groups) - explain_limit} more")
    return Decision({p.id: float(env[p.id][best]) for p in pins},
                    {o: float(env[o][best]) for o in outputs}, feasible, lines)


# ---------------------------------------------------------------------- XML
def _program(text: str | None, where: str, line: int | None, path) -> tuple[str, ...]:
    tokens = tuple((text or "").split())
    if not tokens:
        raise DecisionError(f"{where}: empty program", path, line)
    return tokens


def _numbers(text: str | None, what: str, line: int | None, path) -> list[float]:
    try:
        out = [float(t) for t in (text or "").split()]
    except ValueError:
        raise DecisionError(f"{what}: expected numbers", path, line) from None
    if any(math.isnan(v) for v in out):
        raise DecisionError(f"{what}: NaN is not a value", path, line)
    return out


def _description(data: bytes, path, kind: str) -> etree._Element:
    tree = parse_xml_bytes(data, path, DecisionError, f"an MPEG-21 DIA {kind} description")
    root = tree.getroot()
    errors = schema_errors(load_schema("facecast.schemas", "aqos.xsd"), root)
    if errors:
        line, message = errors[0]
        raise DecisionError(f"not a valid {kind} description: {message}", path, line)
    desc = root.find(f"{_D}Description")
    if desc is None or desc.get(f"{{{XSI_NS}}}type", "").split(":")[-1] != f"{kind}Type":
        raise DecisionError(f"expected a dia:Description of type {kind}Type", path,
                            None if desc is None else desc.sourceline)
    return desc


def aqos_from_xml(data: bytes, path: str | os.PathLike | None = None) -> Aqos:
    """Read an AQoS description (hardened parser, schema-checked, consistency-checked)."""
    desc = _description(data, path, "AdaptationQoS")
    pins: dict[str, Pin] = {}
    for el in desc.findall(f"{_D}IOPin"):
        pid = el.get("id")
        if pid in pins:
            raise DecisionError(f"IOPin {pid} is declared twice", path, el.sourceline)
        values = tuple(_numbers(el.findtext(f"{_D}Values"), f"IOPin {pid}", el.sourceline,
                                path))
        labels = tuple((el.findtext(f"{_D}Labels") or "").split())
        if el.get("kind") == "decision" and (not values or len(set(values)) != len(values)):
            raise DecisionError(f"decision pin {pid} needs distinct values", path, el.sourceline)
        if labels and len(labels) != len(values):
            raise DecisionError(f"IOPin {pid}: {len(labels)} labels for {len(values)} values",
                                path, el.sourceline)
        pins[pid] = Pin(pid, el.get("kind"), values, labels, el.get("unit", ""))
    modules: list[LookUpTable | StackFunction] = []
    known = {p for p, pin in pins.items() if pin.kind != "output"}
    for el in desc.findall(f"{_D}Module"):
        kind = el.get(f"{{{XSI_NS}}}type", "").split(":")[-1]
        if kind == "LookUpTableType":
            axes = tuple(a.get("iOPinRef") for a in el.findall(f"{_D}Axis"))
            for a in axes:
                if a not in pins or pins[a].kind != "decision":
                    raise DecisionError(f"look-up table {el.get('id')}: axis {a} is not a "
                                        "decision pin", path, el.sourceline)
            shape = tuple(len(pins[a].values) for a in axes)
            contents = {}
            for c in el.findall(f"{_D}Content"):
                out = c.get("iOPinRef")
                vals = _numbers(c.text, f"content {out}", c.sourceline, path)
                if len(vals) != int(np.prod(shape)):
                    raise DecisionError(f"content {out}: {len(vals)} values for a table of "
                                        f"shape {shape}", path, c.sourceline)
                contents[out] = np.asarray(vals, dtype=np.float64).reshape(shape)
                known.add(out)
            modules.append(LookUpTable(el.get("id", ""), axes, contents))
        else:
            out = el.get("iOPinRef")
            program = _program(el.text, f"stack function of {out}", el.sourceline, path)
            for t in program:
                if t not in _BINARY and t not in _UNARY and t not in known:
                    try:
                        float(t)
                    except ValueError:
                        raise DecisionError(f"stack function of {out}: {t!r} is neither a "
                                            "known pin nor an operator", path,
                                            el.sourceline) from None
            known.add(out)
            modules.append(StackFunction(out, program))
    missing = [p for p, pin in pins.items() if pin.kind == "output" and p not in known]
    if missing:
        raise DecisionError(f"output pins computed by no module: {', '.join(missing)}", path)
    attributes = {k: v for k, v in desc.attrib.items() if not k.startswith("{")}
    _check_described(desc, attributes, path)
    return Aqos(pins, modules, attributes)


#: The Description attributes facecast writes and reads (the stream described): integers, and
#: numbers; others are kept as they are.
_DESCRIBED_COUNTS = ("frames", "bytes")
_DESCRIBED_NUMBERS = ("fps", "duration")
_WHOLE = re.compile(r"[0-9]{1,18}")


def _check_described(desc: etree._Element, attributes: dict[str, str], path) -> None:
    """The described stream's frames and bytes are whole numbers, its fps and duration finite
    non-negative numbers (an empty fps: unknown); else a DecisionError at the Description."""
    for name in _DESCRIBED_COUNTS:
        text = attributes.get(name)
        if text is not None and not _WHOLE.fullmatch(text.strip()):
            raise DecisionError(f"<Description> {name}={text[:40]!r}: expected a whole number",
                                path, desc.sourceline)
    for name in _DESCRIBED_NUMBERS:
        if attributes.get(name, "").strip() == "":
            continue
        value = xml_number(desc, name, path, DecisionError)
        if not (math.isfinite(value) and value >= 0):
            raise DecisionError(f"<Description> {name}={attributes[name][:40]!r}: expected a "
                                "finite number >= 0", path, desc.sourceline)


def aqos_to_xml(aqos: Aqos) -> bytes:
    """The AQoS description as XML (schema-checked)."""
    root = etree.Element(f"{_D}DIA", nsmap=_NSMAP)
    desc = etree.SubElement(root, f"{_D}Description")
    desc.set(f"{{{XSI_NS}}}type", "dia:AdaptationQoSType")
    for k, v in aqos.attributes.items():
        desc.set(k, v)
    for p in aqos.pins.values():
        el = etree.SubElement(desc, f"{_D}IOPin", id=p.id, kind=p.kind)
        if p.unit:
            el.set("unit", p.unit)
        if p.values:
            etree.SubElement(el, f"{_D}Values").text = " ".join(f"{v:g}" for v in p.values)
        if p.labels:
            etree.SubElement(el, f"{_D}Labels").text = " ".join(p.labels)
    for m in aqos.modules:
        el = etree.SubElement(desc, f"{_D}Module")
        if isinstance(m, LookUpTable):
            el.set(f"{{{XSI_NS}}}type", "dia:LookUpTableType")
            el.set("id", m.id)
            for a in m.axes:
                etree.SubElement(el, f"{_D}Axis", iOPinRef=a)
            for out, table in m.contents.items():
                c = etree.SubElement(el, f"{_D}Content", iOPinRef=out)
                c.text = " ".join(f"{v:.10g}" for v in table.ravel())
        else:
            el.set(f"{{{XSI_NS}}}type", "dia:StackFunctionType")
            el.set("iOPinRef", m.output)
            el.text = " ".join(m.program)
    return _checked(root)


def ucd_from_xml(data: bytes, path: str | os.PathLike | None = None) -> Ucd:
    """Read a UCD description (limits and optimisation goals)."""
    desc = _description(data, path, "UCD")
    limits = [Limit(el.get("name", f"limit{k + 1}"),
                    _program(el.text, "limit constraint", el.sourceline, path))
              for k, el in enumerate(desc.findall(f"{_D}LimitConstraint"))]
    goals = [Goal(el.get("optimize"), _program(el.text, "optimisation constraint",
                                                el.sourceline, path))
             for el in desc.findall(f"{_D}OptimizationConstraint")]
    return Ucd(limits, goals)


def ucd_to_xml(ucd: Ucd) -> bytes:
    """The UCD as XML (schema-checked)."""
    root = etree.Element(f"{_D}DIA", nsmap=_NSMAP)
    desc = etree.SubElement(root, f"{_D}Description")
    desc.set(f"{{{XSI_NS}}}type", "dia:UCDType")
    for lim in ucd.limits:
        etree.SubElement(desc, f"{_D}LimitConstraint", name=lim.name).text = \
            " ".join(lim.program)
    for g in ucd.goals:
        etree.SubElement(desc, f"{_D}OptimizationConstraint", optimize=g.sense).text = \
            " ".join(g.program)
    return _checked(root)


def _checked(root: etree._Element) -> bytes:
    errors = schema_errors(load_schema("facecast.schemas", "aqos.xsd"), root)
    if errors:
        raise DecisionError(f"the description written would not be valid: {errors[0][1]}")
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)
