"""Compiled XSDs: compiled once per thread (a schema keeps its last validation's error log)."""

from __future__ import annotations

import threading

from facecast.xml_safety import load_schema


def test_a_schema_is_compiled_once_per_thread():
    first = load_schema("facecast.schemas", "aqos.xsd")
    assert load_schema("facecast.schemas", "aqos.xsd") is first
    assert load_schema("facecast.schemas", "gbsd.xsd") is not first
    other = []
    t = threading.Thread(target=lambda: other.append(load_schema("facecast.schemas", "aqos.xsd")))
    t.start()
    t.join()
    assert other and other[0] is not first

