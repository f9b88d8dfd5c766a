<?xml version="1.0" encoding="UTF-8"?>
<!-- facecast device profile "phone-svg": a mobile phone with an SVG viewer only (no face
     player), running on batteries (3 h left), for a speech application: the region of
     interest is the jaw (mouth, lips). Portrait 360x640 display; processing class 1 (300 FAP
     values/s), which binds: a full 68-FAP stream at 25 fps is 1,700 values/s. 384 kbit/s of a
     2 Mbit/s (3G) link are available, which does not bind a 1-2 kbit/s FAP stream. Its SVG
     viewer draws 12,100 triangles (paths)/s (triangleRate; the chapter's 484-polygon SVG face
     at 25 fps), which binds a face mesh. See ../README.md, "Usage environment (UED) subset
     and device profiles". -->
<DIA xmlns="urn:mpeg:mpeg21:2003:01-DIA-NS"
     xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xmlns:mpeg7="urn:mpeg:mpeg7:schema:2001"
     xmlns:facecast="urn:facecast:2026:dia-extensions">
  <Description xsi:type="UsageEnvironmentType">
    <UsageEnvironmentProperty xsi:type="TerminalsType">
      <Terminal>
        <TerminalCapability xsi:type="CodecCapabilitiesType">
          <Decoding xsi:type="GraphicsCapabilitiesType">
            <Format><mpeg7:Name xml:lang="en">SVG</mpeg7:Name></Format>
          </Decoding>
        </TerminalCapability>
        <TerminalCapability xsi:type="DisplaysType">
          <Display>
            <DisplayCapability activeDisplay="true" colorCapable="true">
              <Mode refreshRate="60">
                <Resolution horizontal="360" vertical="640"/>
              </Mode>
            </DisplayCapability>
          </Display>
        </TerminalCapability>
        <TerminalCapability xsi:type="PowerCharacteristicsType" runningOnBatteries="true"
                            batteryTimeRemaining="10800"/>
        <TerminalCapability xsi:type="facecast:FaceRenderingType" renderingModes="svg"
                            processingClass="1"
                            triangleRate="12100"/>
      </Terminal>
    </UsageEnvironmentProperty>
    <UsageEnvironmentProperty xsi:type="NetworksType">
      <Network>
        <NetworkCharacteristic xsi:type="NetworkCapabilityType" maxCapacity="2000000"/>
        <NetworkCharacteristic xsi:type="NetworkConditionType">
          <AvailableBandwidth average="384000"/>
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
            <facecast:RegionOfInterest>jaw</facecast:RegionOfInterest>
          </GraphicsPresentationPreferences>
        </UserCharacteristic>
      </User>
    </UsageEnvironmentProperty>
  </Description>
</DIA>
