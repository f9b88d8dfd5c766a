<?xml version="1.0" encoding="UTF-8"?>
<!-- facecast device profile "pda": a PDA (the chapter's Dell Axim class) on Wi-Fi, running on
     batteries (1 h left). Portrait 240x320 display, a 2D player only (no 3D, no SVG viewer);
     processing class 2 (700 FAP values/s), which binds: a full 68-FAP stream at 25 fps is
     1,700 values/s. 128 kbit/s of an 11 Mbit/s (802.11b) link are available, which does not
     bind a 1-2 kbit/s FAP stream. It draws 18,000 triangles/s (triangleRate; the chapter's
     PDA played 1,790 polygons at 10 fps and 750 at 25 fps), which binds a face mesh. See
     ../README.md, "Usage environment (UED) subset and device profiles". -->
<DIA xmlns="urn:mpeg:mpeg21:2003:01-DIA-NS"
     xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xmlns:mpeg7="urn:mpeg:mpeg7:schema:2001"
     xmlns:facecast="urn:facecast:2026:dia-extensions">
  <Description xsi:type="UsageEnvironmentType">
    <UsageEnvironmentProperty xsi:type="TerminalsType">
      <Terminal>
        <TerminalCapability xsi:type="CodecCapabilitiesType">
          <Decoding xsi:type="GraphicsCapabilitiesType">
            <Format><mpeg7:Name xml:lang="en">MPEG-4 FBA</mpeg7:Name></Format>
          </Decoding>
        </TerminalCapability>
        <TerminalCapability xsi:type="DisplaysType">
          <Display>
            <DisplayCapability activeDisplay="true" colorCapable="true">
              <Mode refreshRate="60">
                <Resolution horizontal="240" vertical="320"/>
              </Mode>
            </DisplayCapability>
          </Display>
        </TerminalCapability>
        <TerminalCapability xsi:type="PowerCharacteristicsType" runningOnBatteries="true"
                            batteryTimeRemaining="3600"/>
        <TerminalCapability xsi:type="facecast:FaceRenderingType" renderingModes="2d"
                            processingClass="2"
                            triangleRate="18000"/>
      </Terminal>
    </UsageEnvironmentProperty>
    <UsageEnvironmentProperty xsi:type="NetworksType">
      <Network>
        <NetworkCharacteristic xsi:type="NetworkCapabilityType" maxCapacity="11000000"/>
        <NetworkCharacteristic xsi:type="NetworkConditionType">
          <AvailableBandwidth average="128000"/>
        </NetworkCharacteristic>
      </Network>
    </UsageEnvironmentProperty>
    <UsageEnvironmentProperty xsi:type="UsersType">
      <User>
        <UserCharacteristic xsi:type="PresentationPreferencesType">
          <GraphicsPresentationPreferences>
            <GeometryEmphasis>1.0</GeometryEmphasis>
            <TextureEmphasis>1.0</TextureEmphasis>
            <AnimationEmphasis>1.0</AnimationEmphasis>
          </GraphicsPresentationPreferences>
        </UserCharacteristic>
      </User>
    </UsageEnvironmentProperty>
  </Description>
</DIA>
