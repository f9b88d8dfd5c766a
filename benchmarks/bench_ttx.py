"""Prints what ``facecast ttx`` costs: XML size and dump / compile time per stream.

Streams: a 10-minute generated talking face (benchmarks/bench_fba_bitrate.py) in the
arithmetic and DCT codings and the scalable layout; the default face's .fdp with three levels
(the geometry's own levels when it builds them; else prefix levels as bench_fdp does). Each
round trip is checked to be bit-exact. Run: python benchmarks/bench_ttx.py
"""

from __future__ import annotations

import warnings

from bench_fba_bitrate import talking_face
from bench_fdp import build
from timing import best_of

from facecast.codec.fba import encode_fba, encode_scalable
from facecast.codec.fdp import write_fdp
from facecast.codec.ttx import compile_ttx, dump_ttx


def row(name: str, data: bytes) -> None:
    """One line: binary bytes, XML bytes, dump and compile times; asserts the round trip."""
    xml = dump_ttx(data, name)
    back, _kind = compile_ttx(xml, name)
    assert back == data, f"{name}: the round trip is not bit-exact"
    t_dump = best_of(lambda: dump_ttx(data, name), 3)
    t_compile = best_of(lambda: compile_ttx(xml, name), 3)
    print(f"{name:<28} {len(data):>10,} {len(xml):>12,} {len(xml) / len(data):>6.1f}x "
          f"{t_dump:>8.3f} s {t_compile:>8.3f} s")


def main() -> None:
    """Print the table."""
    seq = talking_face(600.0)
    print(f"{'stream':<28} {'bytes':>10} {'XML bytes':>12} {'ratio':>7} {'dump':>10} "
          f"{'compile':>10}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        row("talking 10 min, arithmetic", encode_fba(seq))
        row("talking 10 min, dct", encode_fba(seq, coding="dct"))
        row("talking 10 min, scalable", encode_scalable(seq)[0])
    scalable, how = build([1000, 5000, 20000])
    row("default face .fdp (3 levels)", write_fdp(scalable)[0])
    print(f"(.fdp levels from {how})")


if __name__ == "__main__":
    main()
