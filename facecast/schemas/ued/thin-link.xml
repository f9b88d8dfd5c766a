<?xml version="1.0" encoding="UTF-8"?>
<!-- facecast device profile "thin-link": a device on mains power behind a link of 16 kbit/s
     (a narrowband dial-up or circuit-switched mobile data link), for a speech application:
     the regions of interest are the jaw and the eyes. 320x240 display, a 2D player and an SVG
     viewer; processing class 4 (2,000 FAP values/s, above the 1,700 of a full 68-FAP stream
     at 25 fps): on this device only the available bandwidth binds. It draws 50,000
     triangles/s (triangleRate); on this link the user waits up to 120 s for a face
     (facecast:StartupDelay: the coarsest built-in 5,000-triangle face's level, 15 kB, takes
     98 s at 1.2 kbit/s). See ../README.md, "Usage environment (UED) subset and device
     profiles". -->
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
              <Mode refreshRate="30">
                <Resolution horizontal="320" vertical="240"/>
              </Mode>
            </DisplayCapability>
          </Display>
        </TerminalCapability>
        <TerminalCapability xsi:type="PowerCharacteristicsType" runningOnBatteries="false"/>
        <TerminalCapability xsi:type="facecast:FaceRenderingType" renderingModes="2d svg"
                            processingClass="4"
                            triangleRate="50000"/>
      </Terminal>
    </UsageEnvironmentProperty>
    <UsageEnvironmentProperty xsi:type="NetworksType">
      <Network>
        <NetworkCharacteristic xsi:type="NetworkCapabilityType" maxCapacity="16000"/>
        <NetworkCharacteristic xsi:type="NetworkConditionType">
          <!-- The 16 kbit/s link also carries the speech audio (GSM full-rate speech codec,
               13 kbit/s) and the packet headers (about 1.8 kbit/s of RTP/UDP/IP at 50 speech
               packets/s with header compression): what is left for the face animation is
               about 1,200 bit/s, below a full FAP stream (1-2 kbit/s). This is the
               bandwidth that binds. -->
          <AvailableBandwidth average="1200"/>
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
            <facecast:RegionOfInterest>jaw eyes</facecast:RegionOfInterest>
            <facecast:StartupDelay>120</facecast:StartupDelay>
          </GraphicsPresentationPreferences>
        </UserCharacteristic>
      </User>
    </UsageEnvironmentProperty>
  </Description>
</DIA>
