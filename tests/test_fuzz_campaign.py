"""The long run's bookkeeping (fuzz/campaign.py): chunks toward a total, a ledger appended after
each, a rerun resuming from the kept corpus, a stopped chunk counted with what it did, and the
report's cumulative table."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("atheris", reason="atheris (the fuzzer) is not installed")

from fuzz.campaign import (  # noqa: E402
    append_chunk,
    executions,
    next_log,
    open_findings,
    progress,
    read_ledger,
)
from fuzz.report import campaign_rows  # noqa: E402
from fuzz.report import main as report_main

ROOT = Path(__file__).resolve().parents[1]


def _fuzz(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fuzz", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=300, **kw)


@pytest.fixture(scope="module")
def campaign(tmp_path_factory) -> Path:
    """A trc campaign toward 300 executions in chunks of at most 200."""
    folder = tmp_path_factory.mktemp("campaign")
    done = _fuzz("trc", "--campaign", str(folder), "--total-runs", "300", "--chunk-runs", "200",
                 "--seed", "1")
    assert done.returncode == 0, done.stdout + done.stderr
    return folder


def test_chunks_reach_the_total_and_each_is_in_the_ledger(campaign):
    ledger = json.loads((campaign / "trc" / "ledger.json").read_text())
    chunks = ledger["chunks"]
    assert [c["executions"] for c in chunks] == [200, 100]  # libFuzzer ran what it was asked
    assert [c["chunk"] for c in chunks] == [1, 2]
    for c in chunks:
        assert c["status"] == "ok" and c["findings"] == []
        assert c["start"] <= c["end"] and c["cov"] > 0 and c["ft"] > 0
        assert (campaign / c["log"]).is_file()
    assert any((campaign / "trc" / "corpus").iterdir()), "the corpus is kept"


def test_a_rerun_at_the_total_adds_no_chunk_and_a_higher_total_resumes(campaign):
    again = _fuzz("trc", "--campaign", str(campaign), "--total-runs", "300")
    assert again.returncode == 0 and "reached" in again.stdout
    assert len(read_ledger(campaign / "trc")["chunks"]) == 2
    corpus = len(list((campaign / "trc" / "corpus").iterdir()))
    more = _fuzz("trc", "--campaign", str(campaign), "--total-runs", "450", "--seed", "2")
    assert more.returncode == 0, more.stdout + more.stderr
    ledger = read_ledger(campaign / "trc")
    assert executions(ledger) == 450 and ledger["chunks"][-1]["executions"] == 150
    # the resumed chunk started from the kept corpus: libFuzzer read it back first
    log = (campaign / ledger["chunks"][-1]["log"]).read_text()
    assert f"{corpus} files found in {campaign / 'trc' / 'corpus'}" in log


def test_max_chunks_bounds_one_invocation(campaign):
    before = len(read_ledger(campaign / "trc")["chunks"])
    one = _fuzz("trc", "--campaign", str(campaign), "--total-runs", "100000", "--chunk-runs",
                "50", "--max-chunks", "1")
    assert one.returncode == 0, one.stdout + one.stderr
    chunks = read_ledger(campaign / "trc")["chunks"]
    assert len(chunks) == before + 1 and chunks[-1]["executions"] == 50


def test_the_report_sums_the_ledger(campaign, capsys):
    rows = {r["target"]: r for r in campaign_rows(campaign, 1_000_000)}
    ledger = read_ledger(campaign / "trc")
    assert rows["trc"]["executions"] == executions(ledger)
    assert rows["trc"]["chunks"] == len(ledger["chunks"])
    assert not rows["trc"]["reached"] and rows["trc"]["open"] == []
    assert report_main(["--campaign", str(campaign)]) == 0
    line = next(ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("| trc "))
    assert f"| {executions(ledger):,} |" in line and "| no |" in line


def test_a_finding_stays_open_until_marked_fixed(tmp_path, capsys):
    folder = tmp_path / "trc"
    folder.mkdir()
    chunk = {"chunk": 1, "start": "a", "end": "b", "executions": 10, "seconds": 1,
             "wall_seconds": 2, "cpu_seconds": 2, "cov": 5, "ft": 6, "peak_rss_mb": 50,
             "status": "FINDING", "findings": ["trc-crash-abc"], "log": "trc/logs/x"}
    (folder / "ledger.json").write_text(json.dumps({"target": "trc", "chunks": [chunk]}))
    assert open_findings(read_ledger(folder)) == ["trc-crash-abc"]
    assert report_main(["--campaign", str(tmp_path), "--fixed", "trc", "nope", "x"]) == 2
    assert report_main(["--campaign", str(tmp_path), "--fixed", "trc", "trc-crash-abc",
                        "readers.py: refused"]) == 0
    assert open_findings(read_ledger(folder)) == []
    assert "| 1 (0) |" in capsys.readouterr().out


def test_progress_reads_libfuzzers_last_status_line():
    text = ("#2\tINITED cov: 10 ft: 11 corp: 1/1b exec/s: 0 rss: 50Mb\n"
            "#4096\tpulse  cov: 12 ft: 30 corp: 3/9b lim: 4 exec/s: 2048 rss: 51Mb\n"
            "#4100\tNEW    cov: 13 ft: 31 corp: 4/9b lim: 4 exec/s: 2050 rss: 51Mb L: 2/2\n"
            "Done 4100 runs in 2 second(s)\n")
    assert progress(text) == (4100, 13, 31)
    assert progress("nothing yet") == (None, None, None)


def test_a_stopped_chunk_is_counted_with_what_it_ran(tmp_path):
    cmd = [sys.executable, "-m", "fuzz", "trc", "--campaign", str(tmp_path), "--total-runs",
           "100000000", "--chunk-seconds", "120"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    log = tmp_path / "trc" / "logs" / "chunk-0001.log"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:  # until libFuzzer has reported executions past 1,000
        if log.exists() and (progress(log.read_text(errors="replace"))[0] or 0) > 1000:
            break
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    out = proc.communicate(timeout=60)[0].decode()
    assert proc.returncode == 130, out
    chunk = read_ledger(tmp_path / "trc")["chunks"][-1]
    assert chunk["status"] == "stopped" and chunk["executions"] > 1000
    assert chunk["findings"] == []


_APPENDER = """
import sys
from pathlib import Path
from fuzz.campaign import append_chunk, next_log
folder = Path(sys.argv[1])
for _ in range(40):
    number, _log = next_log(folder)
    append_chunk(folder, {"chunk": number, "executions": 1, "findings": []})
"""


def test_processes_sharing_a_target_keep_every_chunk_and_log(tmp_path):
    """Two campaign processes on one target (libFuzzer's workers on one corpus): each chunk gets
    its own log number and its ledger entry, none overwritten by the other's."""
    folder = tmp_path / "trc"
    (folder / "logs").mkdir(parents=True)
    procs = [subprocess.Popen([sys.executable, "-c", _APPENDER, str(folder)], cwd=ROOT)
             for _ in range(2)]
    assert [p.wait(120) for p in procs] == [0, 0]
    ledger = read_ledger(folder)
    assert executions(ledger) == 80
    assert sorted(c["chunk"] for c in ledger["chunks"]) == list(range(1, 81))
    assert len(list((folder / "logs").glob("chunk-*.log"))) == 80
    # an entry is added to the ledger as it is at that moment, not as its chunk found it
    stale = read_ledger(folder)
    number, log = next_log(folder)
    assert number == 81 and log.exists()
    append_chunk(folder, {"chunk": number, "executions": 5, "findings": []})
    assert executions(read_ledger(folder)) == executions(stale) + 5
