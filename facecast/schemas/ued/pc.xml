<?xml version="1.0" encoding="UTF-8"?>
<!-- facecast device profile "pc": a desktop PC on a fast wired network. It renders 3D, 2D and
     SVG and processes any face animation (class 5), on mains power; 10 Mbit/s of a 100 Mbit/s
     link are available. Nothing here binds a face animation stream (1-2 kbit/s, at most 1,700
     FAP values/s). It draws 200 million triangles/s (triangleRate): no face mesh binds. See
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
            <Format><mpeg7:Name xml:lang="en">SVG</mpeg7:Name></Format>
          </Decoding>
        </TerminalCapability>
        <TerminalCapability xsi:type="DisplaysType">
          <Display>
            <DisplayCapability activeDisplay="true" colorCapable="true">
              <Mode refreshRate="60">
                <Resolution horizontal="1920" vertical="1080"/>
              </Mode>
            </DisplayCapability>
          </Display>
        </TerminalCapability>
        <TerminalCapability xsi:type="PowerCharacteristicsType" runningOnBatteries="false"/>
        <TerminalCapability xsi:type="facecast:FaceRenderingType" renderingModes="3d 2d svg"
                            processingClass="5"
                            triangleRate="200000000"/>
      </Terminal>
    </UsageEnvironmentProperty>
    <UsageEnvironmentProperty xsi:type="NetworksType">
      <Network>
        <NetworkCharacteristic xsi:type="NetworkCapabilityType" maxCapacity="100000000"/>
        <NetworkCharacteristic xsi:type="NetworkConditionType">
          <AvailableBandwidth average="10000000"/>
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
