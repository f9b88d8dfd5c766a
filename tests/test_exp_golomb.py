"""The vectorised Exp-Golomb writer (``BitWriter.ue_many``) against the code's definition."""

from __future__ import annotations

import numpy as np

from facecast.codec.fba.bits import BitWriter

#: ue(v): (bit length of v + 1) - 1 zeros, then v + 1 in binary.
CODEWORDS = {0: "1", 1: "010", 2: "011", 3: "00100", 4: "00101", 6: "00111", 7: "0001000",
             14: "0001111", 15: "000010000", 1000: "0000000001111101001"}


def _bits(w: BitWriter) -> str:
    return "".join(str(b) for b in w.bits)


def test_ue_many_writes_the_codewords_in_order():
    w = BitWriter()
    w.ue_many(np.array(list(CODEWORDS)))
    assert _bits(w) == "".join(CODEWORDS.values())


def test_ue_many_matches_one_number_at_a_time_and_appends():
    values = np.random.default_rng(3).integers(0, 1 << 40, 300)
    values[::7] = 0
    one, many = BitWriter(), BitWriter()
    one.write(5, 3)
    many.write(5, 3)
    for v in values.tolist():
        one.ue(v)
    many.ue_many(values)
    many.ue_many(np.zeros(0, dtype=np.int64))
    assert one.packed() == many.packed() and len(one) == len(many)
