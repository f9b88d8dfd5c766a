"""Bridges to the face tools people use today: blendshapes, glTF."""
