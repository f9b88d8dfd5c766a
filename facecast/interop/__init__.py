"""Bridges to the face tools people use today: ARKit blendshapes (Live Link Face, MediaPipe),
OpenFace action units, glTF; readers and writers of their files."""
