<?xml version="1.0" encoding="UTF-8"?>
<!-- facecast device profile "laptop": a laptop on Wi-Fi, running on batteries (2 h left). It
     renders 3D, 2D and SVG; processing class 4 (2,000 FAP values/s, above the 1,700 of a full
     68-FAP stream at 25 fps); 2 Mbit/s of a 54 Mbit/s (802.11g) link are available. Nothing
     here binds a face animation stream. It draws 20 million triangles/s (triangleRate): no
     face mesh binds. See ../README.md, "Usage environment (UED) subset and device profiles". -->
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
                <Resolution horizontal="1366" vertical="768"/>
              </Mode>
            </DisplayCapability>
          </Display>
        </TerminalCapability>
        <TerminalCapability xsi:type="PowerCharacteristicsType" runningOnBatteries="true"
                            batteryTimeRemaining="7200"/>
        <TerminalCapability xsi:type="facecast:FaceRenderingType" renderingModes="3d 2d svg"
                            processingClass="4"
                            triangleRate="20000000"/>
      </Terminal>
    </UsageEnvironmentProperty>
    <UsageEnvironmentProperty xsi:type="NetworksType">
      <Network>
        <NetworkCharacteristic xsi:type="NetworkCapabilityType" maxCapacity="54000000"/>
        <NetworkCharacteristic xsi:type="NetworkConditionType">
          <AvailableBandwidth average="2000000"/>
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
