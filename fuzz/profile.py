"""Where a harness's executions spend their time: its function, as the fuzzer calls it, over
the seeds, a corpus and simple mutants of them, under cProfile.

    python -m fuzz.profile TARGET [--corpus DIR] [--mutants 20] [--instrument] [--top 25]

``--instrument`` imports facecast under atheris' instrumentation, as ``python -m fuzz`` does
(the difference between the two timings is the instrumentation's cost).
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import random
import sys
import time
from pathlib import Path

from fuzz.runner import compiled_modules, generate_seeds, harness
from fuzz.support import SETUP_ENV, scratch_dir
from fuzz.targets import TARGETS


def mutants(data: bytes, count: int, rng: random.Random) -> list[bytes]:
    """Byte-level variants of an input: flipped, inserted, deleted bytes and truncations."""
    out = []
    for _ in range(count):
        b = bytearray(data)
        for _ in range(rng.randint(1, 4)):
            if not b:
                break
            i = rng.randrange(len(b))
            kind = rng.random()
            if kind < 0.4:
                b[i] = rng.randrange(256)
            elif kind < 0.6:
                b.insert(i, rng.randrange(256))
            elif kind < 0.8:
                del b[i]
            else:
                del b[i:]
        out.append(bytes(b))
    return out


def main(argv: list[str]) -> int:
    """The command line."""
    p = argparse.ArgumentParser(prog="python -m fuzz.profile")
    p.add_argument("target", choices=sorted(TARGETS))
    p.add_argument("--corpus", type=Path, action="append", default=[])
    p.add_argument("--mutants", type=int, default=20, help="variants of every seed (default 20)")
    p.add_argument("--instrument", action="store_true")
    p.add_argument("--top", type=int, default=25, help="rows of the profile (0: time only)")
    p.add_argument("--sort", default="cumulative", help="pstats order (default cumulative)")
    p.add_argument("--max-len", type=int, default=0, help="cut every input to this length "
                   "(what libFuzzer's -max_len would allow)")
    args = p.parse_args(argv)
    target = TARGETS[args.target]
    work = scratch_dir("facecast-fuzz-profile-")
    os.environ.setdefault(SETUP_ENV, str(work / "setup"))
    generate_seeds(work / "seeds", [target.name])
    files = [f for d in [*target.seed_dirs(), work / "seeds" / target.name, *args.corpus]
             for f in sorted(d.rglob("*")) if f.is_file() and not f.name.startswith(".")]
    seeds = [f.read_bytes() for f in files]
    rng = random.Random(1)
    inputs = seeds + [m for s in seeds for m in mutants(s, args.mutants, rng)]
    if args.max_len:
        inputs = [d[:args.max_len] for d in inputs]
    if args.instrument:
        import atheris

        with atheris.instrument_imports(include=list(target.instrument),
                                        exclude=compiled_modules()):
            run = target.prepare()
    else:
        run = target.prepare()
    entry = harness(target, run)
    for d in seeds:  # warm-up: compiled kernels, caches
        entry(d)
    start = time.perf_counter()
    for d in inputs:
        entry(d)
    plain = time.perf_counter() - start
    print(f"{target.name}: {len(inputs) / plain:.0f} calls/s without the profiler "
          f"({'instrumented' if args.instrument else 'not instrumented'}), "
          f"{plain / len(inputs) * 1e3:.2f} ms a call")
    if args.top <= 0:
        return 0
    profile = cProfile.Profile()
    start = time.perf_counter()
    profile.enable()
    for d in inputs:
        entry(d)
    profile.disable()
    took = time.perf_counter() - start
    sizes = sorted(len(d) for d in inputs)
    print(f"{target.name}: {len(inputs)} inputs ({len(seeds)} seeds and corpus files, sizes "
          f"{sizes[0]}..{sizes[-1]} bytes, median {sizes[len(sizes) // 2]}) in {took:.2f} s "
          f"under cProfile: {len(inputs) / took:.0f} calls/s")
    pstats.Stats(profile, stream=sys.stdout).sort_stats(args.sort).print_stats(args.top)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
