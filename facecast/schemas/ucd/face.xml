<?xml version='1.0' encoding='UTF-8'?>
<!-- facecast's universal constraints (UCD) for a face alone: the mesh level (MESH_LEVEL, the
     FDP stream's AQoS) of a .fdp stream adapted without its animation (facecast adapt
     FACE.fdp). The frame rate the face will be animated at is a fixed value (FPS, 25 unless
     asked), so the limits are the ones of the joint decision (ucd/joint.xml) that concern the
     face: it arrives within the user's start-up delay at the available bandwidth, and the
     triangles drawn per second (TRIANGLES_MESH x FPS) stay within the rendering budget.
     Goals, in order: the smallest geometric error the display shows (ERROR_MESH x
     FACE_PIXELS, never below half a pixel), then the fewest bytes of mesh.
     Programs are reverse Polish; see docs/digital-items.md. -->
<dia:DIA xmlns:dia="urn:mpeg:mpeg21:2003:01-DIA-NS" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance">
  <dia:Description xsi:type="dia:UCDType">
    <dia:LimitConstraint name="startup">STARTUP STARTUP_DELAY le</dia:LimitConstraint>
    <dia:LimitConstraint name="rendering">RENDER_RATE TRIANGLE_RATE le</dia:LimitConstraint>
    <dia:OptimizationConstraint optimize="minimize">VISIBLE_ERROR</dia:OptimizationConstraint>
    <dia:OptimizationConstraint optimize="minimize">BYTES_MESH</dia:OptimizationConstraint>
  </dia:Description>
</dia:DIA>
