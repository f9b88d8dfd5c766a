"""Run one harness in this process (atheris can fuzz once per process) or every harness, each
in a child process, and sum up what libFuzzer printed."""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
import traceback
from dataclasses import asdict, dataclass
from pathlib import Path

from fuzz.support import SETUP_ENV, scratch_dir
from fuzz.targets import TARGETS, Target, errors_of
from fuzz.xml_mutator import crossover_xml, mutate_xml

#: libFuzzer's memory bound for one harness process (RSS, MB); facecast with numpy, lxml,
#: numba and trimesh loaded starts near 250 MB
RSS_LIMIT_MB = 2048


class SlowCall(Exception):
    """A call that took longer than its target's limit, twice in a row (a finding)."""


class Escaped(Exception):
    """An exception other than the target's documented type escaped (a finding)."""


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m fuzz", description="Coverage-guided fuzzing of "
                                "facecast's readers (atheris).")
    p.add_argument("target", nargs="?", help="a target name (see --list), 'all', or several "
                   "names with commas (each in turn, as 'all')")
    p.add_argument("--list", action="store_true", help="list the targets and exit")
    p.add_argument("--seconds", type=float, default=60.0, help="time budget per target "
                   "(default 60)")
    p.add_argument("--seed", type=int, default=0, help="libFuzzer's random seed (0: a new one "
                   "each run; a fixed seed repeats the same mutations, as CI does)")
    p.add_argument("--runs", type=int, default=-1, help="stop after this many executions "
                   "(default: no limit)")
    p.add_argument("--corpus", type=Path, help="a folder keeping the corpus (TARGET/ below it "
                   "for 'all'); default: a temporary folder")
    p.add_argument("--seeds", type=Path, action="append", default=[], help="a further seed "
                   "folder, read only (repeatable)")
    p.add_argument("--artifacts", type=Path, default=None, help="where crashing inputs go "
                   "(default: ./fuzz-artifacts/)")
    p.add_argument("--rss-limit-mb", type=int, default=RSS_LIMIT_MB,
                   help=f"memory bound of the harness process (default {RSS_LIMIT_MB})")
    p.add_argument("--summary", type=Path, help="'all': write the figures as JSON here")
    p.add_argument("--shallow", action="store_true", help="instrument facecast only, not the "
                   "foreign parsers some targets also instrument (trimesh): a faster start")
    p.add_argument("--mutator", choices=("auto", "bytes", "xml"), default="auto",
                   help="auto (default): tree mutations beside libFuzzer's byte mutations for "
                   "the XML targets, bytes alone for the others; bytes or xml force one")
    p.add_argument("--no-generated", action="store_true",
                   help="skip the generated seeds (fuzz/seeds.py)")
    p.add_argument("--campaign", type=Path, help="a long run kept in this folder (corpus, "
                   "ledger.json, logs below DIR/TARGET/), resumed by a rerun: see fuzz/campaign.py")
    p.add_argument("--total-runs", type=int, default=1_000_000, help="--campaign: the "
                   "executions to reach, summed over its chunks (default 1,000,000)")
    p.add_argument("--chunk-seconds", type=float, default=600.0, help="--campaign: fuzzing "
                   "time of one chunk (default 600)")
    p.add_argument("--chunk-runs", type=int, default=0, help="--campaign: at most this many "
                   "executions in one chunk (default: no bound but the total)")
    p.add_argument("--max-chunks", type=int, default=0, help="--campaign: run at most this "
                   "many chunks of each target now (default: until the total)")
    return p


def main(argv: list[str]) -> int:
    """The command line."""
    args = _parser().parse_args(argv)
    if args.list:
        for t in TARGETS.values():
            print(f"{t.name:16} {t.limit:g} s/call  {t.what}")
        return 0
    if args.target is None:
        _parser().print_usage(sys.stderr)
        return 2
    names = list(TARGETS) if args.target == "all" else args.target.split(",")
    unknown = [n for n in names if n not in TARGETS]
    if unknown:
        print(f"unknown target {unknown[0]!r}; try --list", file=sys.stderr)
        return 2
    if args.campaign:
        return campaign(args, names)
    if args.target == "all" or len(names) > 1:
        return run_all(args, names)
    return run_one(TARGETS[names[0]], args)


def campaign(args, names: list[str]) -> int:
    """Each target in turn toward the campaign's total (fuzz/campaign.py)."""
    from fuzz.campaign import run_campaign

    child = ["--rss-limit-mb", str(args.rss_limit_mb), "--mutator", args.mutator]
    if args.seed:
        child += ["--seed", str(args.seed)]
    if args.shallow:
        child.append("--shallow")
    for s in args.seeds:
        child += ["--seeds", str(s)]
    codes = []
    for name in names:  # a finding ends that target's turn, a stop (SIGTERM) every turn
        codes.append(run_campaign(name, args, child))
        if codes[-1] == 130:
            break
    return max(codes)


# ------------------------------------------------------------------------------ one target
def generate_seeds(folder: Path, names: list[str]) -> None:
    """Write the generated seeds of targets below ``folder`` (in a child process, so this one
    imports facecast only under instrumentation)."""
    subprocess.run([sys.executable, "-m", "fuzz.seeds", str(folder), *names], check=True,
                   stdout=subprocess.DEVNULL)


def _seed_files(dirs: list[Path]) -> list[Path]:
    return [p for d in dirs for p in sorted(d.rglob("*")) if p.is_file()]


def harness(target: Target, run) -> callable:
    """The libFuzzer entry point of a target: its function, with the error and time checks."""
    allowed = errors_of(target)

    def call(data: bytes) -> float:
        start = time.perf_counter()
        try:
            run(data)
        except allowed:
            pass
        except Exception as exc:
            where = traceback.extract_tb(exc.__traceback__)[-1]
            raise Escaped(f"{target.name}: {type(exc).__name__} escaped at {where.filename}:"
                          f"{where.lineno}: {exc}"[:2000]) from exc
        return time.perf_counter() - start

    def test_one_input(data: bytes) -> None:
        if call(data) > target.limit:
            took = call(data)  # once more: a first call may include a kernel's compilation
            if took > target.limit:
                raise SlowCall(f"{target.name}: a call took {took:.2f} s (limit "
                               f"{target.limit:g} s) on {len(data)} bytes")
    return test_one_input


def compiled_modules() -> list[str]:
    """facecast's modules holding numba kernels: atheris must leave their bytecode alone
    (numba cannot compile instrumented functions), so their coverage is not traced."""
    import importlib.util

    root = Path(importlib.util.find_spec("facecast").origin).parent
    return sorted("facecast." + ".".join(p.relative_to(root).with_suffix("").parts)
                  for p in root.rglob("*.py") if "njit" in p.read_text(encoding="utf-8"))


def run_one(target: Target, args) -> int:
    """Fuzz one target in this process (atheris.Fuzz ends the process)."""
    import warnings

    import atheris

    warnings.simplefilter("ignore")
    # numba's parallel kernels (the CSV scanner of the bridge readers) on one thread: a fuzz
    # process is one core's work, and starting the thread pool's work for every small input
    # cost more than the kernel (livelink: 1,724 calls/s on one thread, 518 on two). The same
    # compiled code runs; set NUMBA_NUM_THREADS to override.
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    work = scratch_dir(f"facecast-fuzz-{target.name}-")
    corpus = args.corpus or work / "corpus"
    corpus.mkdir(parents=True, exist_ok=True)
    seeds = [*target.seed_dirs(), *args.seeds]
    os.environ.setdefault(SETUP_ENV, str(work / "setup"))  # made once, by the seeds' process
    if not args.no_generated:
        generate_seeds(work / "seeds", [target.name])
        seeds.append(work / "seeds" / target.name)
    artifacts = args.artifacts or Path("fuzz-artifacts")
    artifacts.mkdir(parents=True, exist_ok=True)
    with atheris.instrument_imports(include=["facecast"] if args.shallow
                                    else list(target.instrument),
                                    exclude=compiled_modules()):
        run = target.prepare()
    entry = harness(target, run)
    for seed in _seed_files(seeds):  # warm up (compiled kernels) and check the seeds first
        entry(seed.read_bytes())
    flags = [f"-max_total_time={max(1, round(args.seconds))}", f"-runs={args.runs}",
             f"-rss_limit_mb={args.rss_limit_mb}", f"-timeout={max(10, round(5 * target.limit))}",
             f"-artifact_prefix={artifacts.resolve()}/{target.name}-", "-print_final_stats=1"]
    if args.seed:
        flags.append(f"-seed={args.seed}")
    if target.max_len:
        flags.append(f"-max_len={target.max_len}")
    mutator = target.structure if args.mutator == "auto" else args.mutator
    print(f"fuzz {target.name}: {target.what}; limit {target.limit:g} s per call, "
          f"{args.rss_limit_mb} MB; mutator {mutator}; corpus {corpus}; seeds "
          f"{', '.join(map(str, seeds))}", file=sys.stderr, flush=True)
    extra = {}
    if mutator == "xml":
        extra = {"custom_mutator": lambda data, max_size, seed:
                 mutate_xml(data, max_size, seed, atheris.Mutate),
                 "custom_crossover": crossover_xml}
    atheris.Setup([sys.argv[0], *flags, str(corpus), *map(str, seeds)], entry, **extra)
    atheris.Fuzz()
    return 0


# ------------------------------------------------------------------------------ every target
@dataclass
class Result:
    """What one harness run reported."""

    target: str
    seconds: float
    executions: int | None
    execs_per_s: float | None
    coverage: int | None
    features: int | None
    peak_rss_mb: int | None
    status: str
    log: str


def _last_int(pattern: str, text: str) -> int | None:
    found = re.findall(pattern, text)
    return int(found[-1]) if found else None


def parse_log(name: str, text: str, seconds: float, code: int, log: Path) -> Result:
    """The figures of one harness run from libFuzzer's output."""
    execs = _last_int(r"stat::number_of_executed_units:\s*(\d+)", text)
    if execs is None:
        execs = _last_int(r"Done (\d+) runs", text)
    status = "ok" if code == 0 else "FINDING"
    if code != 0:
        m = re.search(r"(Escaped|SlowCall): ([^\n]*)", text) or \
            re.search(r"==\d+== ERROR: libFuzzer: ([^\n]*)", text)
        status += ": " + (m.group(0) if m else f"exit {code}")
    done = re.findall(r"Done \d+ runs in (\d+) second", text)
    if done:  # libFuzzer's own fuzzing time (without the start-up)
        seconds = float(done[-1])
    return Result(name, round(seconds, 1), execs,
                  round(execs / seconds, 1) if execs and seconds else None,
                  _last_int(r"cov: (\d+)", text), _last_int(r"ft: (\d+)", text),
                  _last_int(r"stat::peak_rss_mb:\s*(\d+)", text), status, str(log))


def run_all(args, names: list[str]) -> int:
    """Targets in turn, each in a child process; a table of the figures."""
    work = scratch_dir("facecast-fuzz-all-")
    logs = (args.corpus or work) / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault(SETUP_ENV, str(work / "setup"))
    if not args.no_generated:  # every target's seeds at once (the shared inputs made once)
        generate_seeds(work / "seeds", names)
    results = []
    for name in names:
        cmd = [sys.executable, "-m", "fuzz", name, "--seconds", str(args.seconds),
               "--runs", str(args.runs), "--rss-limit-mb", str(args.rss_limit_mb)]
        if args.seed:
            cmd += ["--seed", str(args.seed)]
        if args.corpus:
            cmd += ["--corpus", str(args.corpus / name)]
        if args.artifacts:
            cmd += ["--artifacts", str(args.artifacts)]
        cmd += ["--no-generated", "--mutator", args.mutator]
        if args.shallow:
            cmd.append("--shallow")
        if not args.no_generated:
            cmd += ["--seeds", str(work / "seeds" / name)]
        for s in args.seeds:
            cmd += ["--seeds", str(s)]
        log = logs / f"{name}.log"
        start = time.perf_counter()
        with open(log, "wb") as out:
            code = subprocess.run(cmd, stdout=out, stderr=subprocess.STDOUT,
                                  env={**os.environ, "PYTHONUNBUFFERED": "1"}).returncode
        took = time.perf_counter() - start
        r = parse_log(name, log.read_text(errors="replace"), min(took, args.seconds), code, log)
        results.append(r)
        print(f"{r.target:16} {r.executions or 0:>9} execs {r.execs_per_s or 0:>8} /s  cov "
              f"{r.coverage or 0:>5} ft {r.features or 0:>6}  rss {r.peak_rss_mb or 0:>5} MB  "
              f"{r.status}", flush=True)
    if args.summary:
        args.summary.write_text(json.dumps([asdict(r) for r in results], indent=1) + "\n")
    return 0 if all(r.status == "ok" for r in results) else 1
