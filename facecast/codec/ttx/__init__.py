"""The XML round trip (TTX) of facecast's binary structures: every field of a .fdp stream
and of an .fba bitstream as readable XML, and the XML compiled back, bit for bit."""
