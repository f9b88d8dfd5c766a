"""Usage environment descriptions (UED): the shipped device profiles, the values read, errors."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import pytest
from lxml import etree

from facecast.adaptation.context import (
    FACECAST_NS,
    PROCESSING_BUDGETS,
    PROFILES,
    Context,
    ContextError,
    context_from_xml,
    profile_path,
    read_context,
    ued_schema,
)
from facecast.errors import FacecastError, FileLocatedError, OptionError
from facecast.mpeg4.loa import REGIONS

REPO = Path(__file__).resolve().parents[1]
SCHEMAS = REPO / "facecast" / "schemas"
INF = math.inf

HEAD = ('<?xml version="1.0" encoding="UTF-8"?>\n'
        '<DIA xmlns="urn:mpeg:mpeg21:2003:01-DIA-NS"\n'
        '     xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"\n'
        '     xmlns:mpeg7="urn:mpeg:mpeg7:schema:2001"\n'
        f'     xmlns:facecast="{FACECAST_NS}">\n'
        '  <Description xsi:type="UsageEnvironmentType">\n')
TAIL = '  </Description>\n</DIA>\n'


def ued(*properties: str) -> bytes:
    """A UED document with the given UsageEnvironmentProperty elements."""
    return (HEAD + "".join(properties) + TAIL).encode()


def terminal(*capabilities: str) -> str:
    return ('    <UsageEnvironmentProperty xsi:type="TerminalsType">\n      <Terminal>\n'
            + "".join(f"        {c}\n" for c in capabilities)
            + '      </Terminal>\n    </UsageEnvironmentProperty>\n')


def network(*characteristics: str) -> str:
    return ('    <UsageEnvironmentProperty xsi:type="NetworksType">\n      <Network>\n'
            + "".join(f"        {c}\n" for c in characteristics)
            + '      </Network>\n    </UsageEnvironmentProperty>\n')


def user(*content: str) -> str:
    return ('    <UsageEnvironmentProperty xsi:type="UsersType">\n      <User>\n'
            '        <UserCharacteristic xsi:type="PresentationPreferencesType">\n'
            + "".join(f"          {c}\n" for c in content)
            + '        </UserCharacteristic>\n      </User>\n    </UsageEnvironmentProperty>\n')


def capability(max_capacity=None, min_guaranteed=None) -> str:
    attrs = "".join(f' {k}="{v}"' for k, v in (("maxCapacity", max_capacity),
                                                ("minGuaranteed", min_guaranteed))
                    if v is not None)
    return f'<NetworkCharacteristic xsi:type="NetworkCapabilityType"{attrs}/>'


def condition(**figures) -> str:
    attrs = "".join(f' {k}="{v}"' for k, v in figures.items())
    return (f'<NetworkCharacteristic xsi:type="NetworkConditionType">'
            f'<AvailableBandwidth{attrs}/></NetworkCharacteristic>')


def rendering(modes="2d", level="3") -> str:
    return (f'<TerminalCapability xsi:type="facecast:FaceRenderingType" renderingModes="{modes}"'
            f' processingClass="{level}"/>')


def line_of(data: bytes, needle: str) -> int:
    """The 1-based line of the first occurrence of ``needle``."""
    text = data.decode()
    return text[:text.index(needle)].count("\n") + 1


# ---------------------------------------------------------------------------------------------
# the profiles

# name: display, rendering, class, budget, batteries, battery s, bandwidth, capacity, ROI
DOCUMENTED = {
    "pc": ((1920, 1080), {"3d", "2d", "svg"}, 5, INF, False, None, 10e6, 100e6, ()),
    "laptop": ((1366, 768), {"3d", "2d", "svg"}, 4, 2000.0, True, 7200.0, 2e6, 54e6, ()),
    "pda": ((240, 320), {"2d"}, 2, 700.0, True, 3600.0, 128e3, 11e6, ()),
    "phone-svg": ((360, 640), {"svg"}, 1, 300.0, True, 10800.0, 384e3, 2e6, (0,)),
    "thin-link": ((320, 240), {"2d", "svg"}, 4, 2000.0, False, None, 1200.0, 16e3, (0, 1)),
}


def test_profiles_tuple_matches_the_shipped_files():
    assert set(PROFILES) == set(DOCUMENTED)
    shipped = {p.stem for p in (SCHEMAS / "ued").glob("*.xml")}
    assert shipped == set(PROFILES)


@pytest.mark.parametrize("name", PROFILES)
def test_profile_is_valid_against_the_xsd(name):
    schema = etree.XMLSchema(etree.parse(str(SCHEMAS / "ued.xsd")))
    doc = etree.parse(str(SCHEMAS / "ued" / f"{name}.xml"))
    assert schema.validate(doc), schema.error_log
    assert profile_path(name).is_file()


@pytest.mark.parametrize("name", PROFILES)
def test_profile_gives_the_documented_values(name):
    ctx = read_context(name)
    display, modes, level, budget, batteries, seconds, bandwidth, cap, roi = DOCUMENTED[name]
    assert ctx.name == name
    assert ctx.display == display
    assert ctx.rendering == frozenset(modes)
    assert ctx.processing_class == level
    assert ctx.processing_budget == budget == PROCESSING_BUDGETS[level]
    assert ctx.running_on_batteries is batteries
    assert ctx.battery_seconds == seconds
    assert ctx.bandwidth == bandwidth
    assert ctx.capacity == cap
    assert ctx.region_of_interest == roi
    assert ctx.animation_emphasis == 1.0
    assert ctx.refresh_rate in (30.0, 60.0)


def test_profiles_bind_where_documented():
    # a FAP stream is 1-2 kbit/s and a full 68-FAP stream at 25 fps is 1,700 values/s
    full_rate = 68 * 25
    bandwidth_bound = {n for n in PROFILES if read_context(n).bandwidth < 2000}
    processing_bound = {n for n in PROFILES if read_context(n).processing_budget < full_rate}
    assert bandwidth_bound == {"thin-link"}
    assert processing_bound == {"pda", "phone-svg"}


def test_decoding_formats():
    assert read_context("pda").decoding == {"MPEG-4 FBA"}
    assert read_context("phone-svg").decoding == {"SVG"}
    assert read_context("pc").decoding == {"MPEG-4 FBA", "SVG"}


def test_processing_budgets():
    assert dict(PROCESSING_BUDGETS) == {1: 300.0, 2: 700.0, 3: 1200.0, 4: 2000.0, 5: INF}
    with pytest.raises(TypeError):
        PROCESSING_BUDGETS[6] = 1.0  # read-only


def test_profiles_are_package_data():
    config = tomllib.loads((REPO / "pyproject.toml").read_text())
    patterns = config["tool"]["setuptools"]["package-data"]["facecast.schemas"]
    assert "ued/*.xml" in patterns and "*.xsd" in patterns


def test_profile_names_never_read_the_working_directory(tmp_path, monkeypatch):
    (tmp_path / "pc").write_bytes(b"not xml")
    (tmp_path / "pc.xml").write_bytes(b"not xml")
    monkeypatch.chdir(tmp_path)
    assert read_context("pc").display == (1920, 1080)


# ---------------------------------------------------------------------------------------------
# inputs, defaults, precedence


def test_inputs_of_a_profile():
    pins = read_context("thin-link").inputs()
    assert pins["BANDWIDTH"] == 1200.0
    assert pins["CAPACITY"] == 16000.0
    assert pins["PROCESSING_BUDGET"] == 2000.0
    assert pins["PROCESSING_CLASS"] == 4.0
    assert pins["ANIMATION_EMPHASIS"] == 1.0
    assert pins["DISPLAY_PIXELS"] == 320 * 240
    assert (pins["DISPLAY_WIDTH"], pins["DISPLAY_HEIGHT"]) == (320.0, 240.0)
    assert pins["BATTERY"] == 0.0 and pins["BATTERY_SECONDS"] == INF
    assert (pins["RENDER_3D"], pins["RENDER_2D"], pins["RENDER_SVG"]) == (0.0, 1.0, 1.0)
    assert pins["ROI_JAW"] == pins["ROI_EYES"] == 1.0 and pins["ROI_NOSE"] == 0.0
    assert all(isinstance(v, float) for v in pins.values())
    assert {f"ROI_{name.upper()}" for name in REGIONS.values()} <= set(pins)

    laptop = read_context("laptop").inputs()
    assert laptop["BATTERY"] == 1.0 and laptop["BATTERY_SECONDS"] == 7200.0
    assert read_context("pc").inputs()["PROCESSING_BUDGET"] == INF


def test_network_only_ued_gets_the_defaults():
    ctx = context_from_xml(ued(network(condition(average=64000))), name="minimal")
    assert ctx == Context(name="minimal", display=None, rendering=frozenset(),
                          processing_class=5, processing_budget=INF,
                          running_on_batteries=False, battery_seconds=None, bandwidth=64000.0,
                          capacity=None, region_of_interest=(), animation_emphasis=1.0)
    pins = ctx.inputs()
    assert pins["DISPLAY_PIXELS"] == INF and pins["PROCESSING_BUDGET"] == INF
    assert pins["RENDER_3D"] == pins["RENDER_2D"] == pins["RENDER_SVG"] == 1.0  # unknown
    assert pins["BATTERY"] == 0.0 and pins["ANIMATION_EMPHASIS"] == 1.0
    assert ctx.name == "minimal"
    assert context_from_xml(ued(network(condition(average=1)))).name == "ued"


@pytest.mark.parametrize("chars,expected", [
    ((capability(16000, 8000), condition(average=1200, minimum=800, maximum=4000)), 1200.0),
    ((capability(16000, 8000), condition(minimum=800, maximum=4000)), 8000.0),
    ((capability(16000, 8000),), 8000.0),
    ((capability(16000),), 16000.0),
    ((capability(min_guaranteed=500),), 500.0),
    ((condition(average=0),), 0.0),
    ((condition(maximum=9000),), INF),
    ((), INF),
])
def test_bandwidth_precedence(chars, expected):
    ctx = context_from_xml(ued(network(*chars)))
    assert ctx.bandwidth == expected


def test_no_network_at_all():
    ctx = context_from_xml(ued(terminal(rendering("3d", "2"))))
    assert ctx.bandwidth == INF and ctx.capacity is None
    assert ctx.rendering == {"3d"} and ctx.processing_class == 2
    assert ctx.processing_budget == 700.0


def test_values_read_by_the_user_part():
    doc = ued(user('<GraphicsPresentationPreferences><GeometryEmphasis>0.2</GeometryEmphasis>'
                   '<TextureEmphasis>0.3</TextureEmphasis><AnimationEmphasis>0.75'
                   '</AnimationEmphasis></GraphicsPresentationPreferences>'))
    assert context_from_xml(doc).animation_emphasis == 0.75


@pytest.mark.parametrize("names,numbers", [
    ("jaw", (0,)),
    ("eyes jaw", (0, 1)),
    ("ears  nose\n cheeks eyebrows jaw eyes jaw", (0, 1, 2, 3, 5, 6)),
    ("highlevel head", (-1, 4)),
])
def test_region_of_interest_names_map_to_region_numbers(names, numbers):
    doc = ued(user(f"<facecast:RegionOfInterest>{names}</facecast:RegionOfInterest>"))
    assert context_from_xml(doc).region_of_interest == numbers


def test_every_region_name_is_accepted_and_the_xsd_lists_exactly_them():
    for number, name in REGIONS.items():
        doc = ued(user("<GraphicsPresentationPreferences><facecast:RegionOfInterest>"
                       f"{name}</facecast:RegionOfInterest></GraphicsPresentationPreferences>"))
        assert context_from_xml(doc).region_of_interest == (number,)
    xsd = etree.parse(str(SCHEMAS / "facecast-dia.xsd"))
    xs = {"xs": "http://www.w3.org/2001/XMLSchema"}
    names = xsd.xpath("//xs:simpleType[@name='RegionNameType']//xs:enumeration/@value",
                      namespaces=xs)
    assert set(names) == set(REGIONS.values())
    low = xsd.xpath("//xs:simpleType[@name='ProcessingClassType']//xs:minInclusive/@value",
                    namespaces=xs)
    high = xsd.xpath("//xs:simpleType[@name='ProcessingClassType']//xs:maxInclusive/@value",
                     namespaces=xs)
    assert set(range(int(low[0]), int(high[0]) + 1)) == set(PROCESSING_BUDGETS)


def test_active_display_and_power():
    displays = ('<TerminalCapability xsi:type="DisplaysType">'
                '<Display><DisplayCapability activeDisplay="false"><Mode refreshRate="50">'
                '<Resolution horizontal="800" vertical="600"/></Mode></DisplayCapability>'
                '</Display><Display><DisplayCapability activeDisplay="true">'
                '<Mode><Resolution horizontal="640" vertical="480"/></Mode>'
                '<Mode><Resolution horizontal="320" vertical="200"/></Mode>'
                '</DisplayCapability></Display></TerminalCapability>')
    power = ('<TerminalCapability xsi:type="PowerCharacteristicsType" runningOnBatteries="1"'
             ' batteryTimeRemaining="90.5"/>')
    ctx = context_from_xml(ued(terminal(displays, power)))
    assert ctx.display == (640, 480) and ctx.refresh_rate is None
    assert ctx.running_on_batteries and ctx.battery_seconds == 90.5
    assert ctx.inputs()["BATTERY_SECONDS"] == 90.5


def test_permissive_where_real_ueds_carry_more():
    doc = ued(
        terminal('<TerminalCapability xsi:type="CodecCapabilitiesType"><Decoding '
                 'xsi:type="VideoCapabilitiesType"><Format href="urn:example:cs:1">MPEG-4 FBA'
                 '</Format></Decoding><Encoding><Format><mpeg7:Name>x</mpeg7:Name></Format>'
                 '</Encoding></TerminalCapability>',
                 '<TerminalCapability xsi:type="StoragesType"><Storage size="1"/>'
                 '</TerminalCapability>',
                 '<TerminalCapability xsi:type="DisplaysType" id="d1"><Display>'
                 '<DisplayCapability colorCapable="true" bitsPerPixel="16">'
                 '<ScreenSize horizontal="5" vertical="4"/><Mode refreshRate="59.94">'
                 '<Resolution horizontal="176" vertical="144"/></Mode></DisplayCapability>'
                 '</Display></TerminalCapability>',
                 '<x:Vendor xmlns:x="urn:example:vendor">anything</x:Vendor>'),
        network(capability(64000), '<NetworkCharacteristic xsi:type="NetworkConditionType" '
                'duration="PT1S"><Delay packetTwoWay="100"/><AvailableBandwidth average="3000"'
                ' variance="10"/><Error packetLossRate="0.01"/></NetworkCharacteristic>'),
        '    <UsageEnvironmentProperty xsi:type="NaturalEnvironmentsType"><NaturalEnvironment>'
        '<Location/></NaturalEnvironment></UsageEnvironmentProperty>\n',
        user('<FocusOfAttention/>', '<GraphicsPresentationPreferences><AnimationEmphasis>0.5'
             '</AnimationEmphasis><x:Extra xmlns:x="urn:example:vendor"/>'
             '</GraphicsPresentationPreferences>', '<AudioPresentationPreferences volume="3"/>'),
    )
    ctx = context_from_xml(doc)
    assert ctx.decoding == {"MPEG-4 FBA"}  # Encoding formats are not decoding formats
    assert ctx.display == (176, 144) and ctx.refresh_rate == 59.94
    assert ctx.bandwidth == 3000.0 and ctx.capacity == 64000.0
    assert ctx.animation_emphasis == 0.5


def test_context_construction_is_checked():
    good = read_context("pda")
    with pytest.raises(ContextError, match="processing_class"):
        Context(**{**good.__dict__, "processing_class": 7})
    with pytest.raises(ContextError, match="rendering"):
        Context(**{**good.__dict__, "rendering": frozenset({"vr"})})
    with pytest.raises(ContextError, match="region_of_interest"):
        Context(**{**good.__dict__, "region_of_interest": (1, 0)})


# ---------------------------------------------------------------------------------------------
# sources


def test_context_file_given_by_path(tmp_path):
    target = tmp_path / "my device.xml"
    target.write_bytes(profile_path("phone-svg").read_bytes())
    for source in (target, str(target)):
        ctx = read_context(source)
        assert ctx.name == "my device"
        assert ctx.region_of_interest == (0,) and ctx.processing_class == 1


def test_context_from_bytes():
    data = profile_path("pda").read_bytes()
    assert read_context(data).display == (240, 320)
    assert read_context(bytearray(data)).processing_class == 2


def test_unknown_profile_lists_the_known_ones():
    with pytest.raises(ContextError) as info:
        read_context("phone")
    message = str(info.value)
    # the source is the name given as the context, never a placeholder for a missing file
    assert message.startswith("context phone: unknown device profile") and "<input>" not in message
    assert isinstance(info.value, OptionError) and info.value.value == "phone"
    assert info.value.worded("--context").startswith("--context phone: unknown device profile")
    for name in PROFILES:
        assert name in message
    with pytest.raises(ContextError, match="known profiles are pc, laptop"):
        profile_path("tablet")


def test_missing_file_is_named(tmp_path):
    missing = tmp_path / "nowhere.xml"
    with pytest.raises(ContextError, match="no such UED file") as info:
        read_context(missing)
    assert info.value.path == str(missing)
    with pytest.raises(ContextError, match="directory"):
        read_context(tmp_path)


def test_wrong_source_type():
    with pytest.raises(ContextError, match="profile name"):
        read_context(42)  # type: ignore[arg-type]


def test_malformed_xml_names_file_and_line(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_bytes(HEAD.encode() + b"    <UsageEnvironmentProperty>\n  </Description>\n")
    with pytest.raises(ContextError, match="not well-formed") as info:
        read_context(bad)
    assert info.value.path == str(bad) and info.value.line is not None
    assert str(info.value).startswith(f"{bad}:{info.value.line}:")
    with pytest.raises(ContextError, match="empty") as info:
        context_from_xml(b"  ")
    assert info.value.path is None and "<input>" not in str(info.value)


def test_an_error_without_a_file_shows_no_placeholder_and_takes_its_source_later(tmp_path):
    bare = ContextError("the UED is empty")
    assert str(bare) == "the UED is empty"
    assert str(ContextError("bad value", line=4)) == "line 4: bad value"
    assert str(ContextError("bad byte", offset=9)) == "byte 9: bad byte"
    where = tmp_path / "device.xml"
    assert bare.located(where) is bare
    assert str(bare) == f"{where}: the UED is empty" == bare.args[0]
    placed = ContextError("bad", tmp_path / "first.xml", 2)
    assert str(placed.located(where)) == f"{tmp_path / 'first.xml'}:2: bad"  # kept, not moved


@pytest.mark.parametrize("doc,needle,match", [
    (ued(network(condition(average=-100))), "AvailableBandwidth", "average"),
    (ued(network(capability(max_capacity="-16000"))), "NetworkCapabilityType", "maxCapacity"),
    (ued(network(condition(average="1.5e3"))), "AvailableBandwidth", "average"),
    (ued(user("<GraphicsPresentationPreferences><AnimationEmphasis>1.5</AnimationEmphasis>"
              "</GraphicsPresentationPreferences>")), "AnimationEmphasis", "AnimationEmphasis"),
    (ued(user("<GraphicsPresentationPreferences><AnimationEmphasis>NaN</AnimationEmphasis>"
              "</GraphicsPresentationPreferences>")), "AnimationEmphasis", "AnimationEmphasis"),
    (ued(user("<facecast:RegionOfInterest>jaw mouth</facecast:RegionOfInterest>")),
     "RegionOfInterest", "face region names .*jaw"),
    (ued(terminal(rendering("2d", "7"))), "FaceRenderingType", "processingClass"),
    (ued(terminal(rendering("2d", "0"))), "FaceRenderingType", "processingClass"),
    (ued(terminal(rendering("3D", "2"))), "FaceRenderingType", "rendering modes"),
    (ued(terminal('<TerminalCapability xsi:type="DisplaysType"><Display><DisplayCapability>'
                  '<Mode><Resolution horizontal="0" vertical="10"/></Mode></DisplayCapability>'
                  '</Display></TerminalCapability>')), "DisplaysType", "horizontal"),
    (ued(terminal('<TerminalCapability xsi:type="PowerCharacteristicsType" '
                  'runningOnBatteries="yes"/>')), "PowerCharacteristicsType",
     "runningOnBatteries"),
    (ued(terminal('<TerminalCapability xsi:type="PowerCharacteristicsType" '
                  'batteryTimeRemaining="-1"/>')), "PowerCharacteristicsType",
     "batteryTimeRemaining"),
    (ued(terminal('<TerminalCapability xsi:type="WarpDriveType"/>')), "WarpDriveType",
     "does not resolve"),
    (ued(), "<Description", "UsageEnvironmentProperty"),
])
def test_schema_invalid_values_name_file_and_line(tmp_path, doc, needle, match):
    path = tmp_path / "device.xml"
    path.write_bytes(doc)
    with pytest.raises(ContextError, match=match) as info:
        read_context(path)
    assert info.value.path == str(path)
    assert info.value.line == line_of(doc, needle)
    assert isinstance(info.value, FileLocatedError | FacecastError)


@pytest.mark.parametrize("doc,needle,match", [
    (ued(network(capability(16000), condition(average=20000))), "AvailableBandwidth",
     "exceeds the network's maxCapacity"),
    (ued(network(condition(average=5000, maximum=4000))), "AvailableBandwidth",
     "average .* exceeds its maximum"),
    (ued(network(capability(1000, 2000))), "NetworkCapabilityType", "minGuaranteed"),
    (ued(terminal(rendering(), rendering("svg", "1"))), 'renderingModes="svg"', "not several"),
    (ued(user("<facecast:Region>jaw</facecast:Region>")), "facecast:Region>",
     "unknown facecast extension element"),
    (ued(terminal('<facecast:RegionOfInterest>jaw</facecast:RegionOfInterest>')),
     "facecast:RegionOfInterest", "belongs in"),
])
def test_inconsistent_values_name_the_line(doc, needle, match):
    with pytest.raises(ContextError, match=match) as info:
        context_from_xml(doc, path="ctx.xml")
    assert info.value.path == "ctx.xml"
    assert info.value.line == line_of(doc, needle)


def test_a_gbsd_is_not_a_context(tmp_path):
    from facecast.codec.gbsd import Unit, gbsd_bytes

    data = gbsd_bytes([Unit(":FBA:Unit", 0, 10, "R0 L3 T0 S0")])
    path = tmp_path / "stream.gbsd.xml"
    path.write_bytes(data)
    with pytest.raises(ContextError, match="not a usage environment description.*gBSDType") \
            as info:
        read_context(path)
    assert info.value.path == str(path)
    assert info.value.line == line_of(data, "<dia:Description")


@pytest.mark.parametrize("data,match", [
    (b'<FaceDefinition xmlns="urn:facecast:fdp:1" version="1" name="x"/>', "root element is "
     "<FaceDefinition> in namespace urn:facecast:fdp:1"),
    (b"<DIA/>", "no namespace"),
    (b'<DIA xmlns="urn:mpeg:mpeg21:2003:01-DIA-NS"/>', "holds no dia:Description"),
    (b'<DIA xmlns="urn:mpeg:mpeg21:2003:01-DIA-NS">\n<Description/></DIA>', "no xsi:type"),
])
def test_other_documents_are_not_contexts(data, match):
    with pytest.raises(ContextError, match=match) as info:
        context_from_xml(data, path="x.xml")
    assert info.value.line is not None


XXE = b"""<?xml version="1.0"?>
<!DOCTYPE DIA [<!ENTITY secret SYSTEM "file:///etc/passwd">]>
<DIA xmlns="urn:mpeg:mpeg21:2003:01-DIA-NS">&secret;</DIA>
"""
LAUGHS = (b'<?xml version="1.0"?>\n<!DOCTYPE DIA [\n <!ENTITY a "ha">\n'
          + b"".join(f' <!ENTITY {chr(98 + i)} "{("&" + chr(97 + i) + ";") * 10}">\n'.encode()
                     for i in range(9))
          + b']>\n<DIA xmlns="urn:mpeg:mpeg21:2003:01-DIA-NS">&j;</DIA>\n')


@pytest.mark.parametrize("data", [XXE, LAUGHS], ids=["xxe", "billion-laughs"])
def test_entity_tricks_are_refused(tmp_path, data):
    path = tmp_path / "evil.xml"
    path.write_bytes(data)
    with pytest.raises(ContextError, match="DOCTYPE") as info:
        read_context(path)
    assert info.value.line == 2 and info.value.path == str(path)
    assert "root:" not in str(info.value)


def test_the_schema_is_compiled_once():
    assert ued_schema() is ued_schema()
