"""MPEG-21 DIA adaptation of face streams: usage environments (context), the AQoS of a stream
and the decision under the UCD, the XSLT on the gBSD, the generic gBSDtoBin, the engine that
joins them, and the adaptation server and client."""
