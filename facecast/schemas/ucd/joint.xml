<?xml version='1.0' encoding='UTF-8'?>
<!-- facecast's universal constraints (UCD) for one decision over a Digital Item: the face's mesh
     level (MESH_LEVEL, the FDP stream's AQoS) together with the animation's level of
     articulation per region and frame rate (the FAP stream's AQoS), under one set of limits.
     The joint outputs RENDER_RATE, STARTUP, ERROR_PX and VISIBLE_ERROR are the stack functions
     facecast.adaptation.joint adds to the joined AQoS.
     Limits: the animation's bitrate within the available bandwidth; the face, sent once before
     the animation starts, within the user's start-up delay at that bandwidth; the FAP decoding
     and animation within the processing budget; the triangles drawn per second (TRIANGLES_MESH x
     FPS) within the rendering budget.
     Goals, in order (later ones break ties): the animation's goal of the default UCD (the
     highest quality, less the share of the cost the animation emphasis lets go); then the
     smallest geometric error the display shows (ERROR_MESH x FACE_PIXELS, never below half a
     pixel: finer levels look the same); then the fewest bytes of mesh.
     Programs are reverse Polish; see docs/digital-items.md. -->
<dia:DIA xmlns:dia="urn:mpeg:mpeg21:2003:01-DIA-NS" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance">
  <dia:Description xsi:type="dia:UCDType">
    <dia:LimitConstraint name="bandwidth">BITRATE BANDWIDTH le</dia:LimitConstraint>
    <dia:LimitConstraint name="startup">STARTUP STARTUP_DELAY le</dia:LimitConstraint>
    <dia:LimitConstraint name="processing">COST PROCESSING_BUDGET le</dia:LimitConstraint>
    <dia:LimitConstraint name="rendering">RENDER_RATE TRIANGLE_RATE le</dia:LimitConstraint>
    <dia:OptimizationConstraint optimize="maximize">QUALITY ANIMATION_EMPHASIS mul 1 ANIMATION_EMPHASIS sub COST mul COST_FULL 1e-12 max div sub</dia:OptimizationConstraint>
    <dia:OptimizationConstraint optimize="minimize">VISIBLE_ERROR</dia:OptimizationConstraint>
    <dia:OptimizationConstraint optimize="minimize">BYTES_MESH</dia:OptimizationConstraint>
  </dia:Description>
</dia:DIA>
