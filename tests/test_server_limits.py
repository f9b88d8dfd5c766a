"""Two limits of `facecast serve` against clients that hold what they can (issue 17): a client
that never completes its request header is cut off after --header-timeout (one process and
gunicorn's workers alike), and the memory of large UED bodies is given back afterwards."""

from __future__ import annotations

import asyncio
import signal
import socket
import time
from pathlib import Path

import pytest

pytest.importorskip("aiohttp")

from facecast.adaptation import memory  # noqa: E402
from tests.test_server_workers import Server  # noqa: E402

ROOT_UED = Path(__file__).resolve().parents[1] / "facecast" / "schemas" / "ued" / "pc.xml"


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    from facecast.cli import main
    from facecast.codec.fap_text import write_fap
    from tests.conftest import all_faps_sequence

    folder = tmp_path_factory.mktemp("root")
    write_fap(all_faps_sequence(20), folder / "a.fap")
    assert main(["encode", str(folder / "a.fap"), "--scalable", "-o", str(folder / "a.fba"),
                 "--gbsd", str(folder / "a.gbsd.xml"), "-q"]) == 0
    return folder


def _port(url: str) -> int:
    return int(url.rsplit(":", 1)[1])


def _dribble(port: int, pause: float, limit: float) -> tuple[int, float]:
    """Send a request header a byte at a time; how many bytes went before the server closed
    the connection, and after how long (limit: give up, the connection still open)."""
    header = b"GET /health HTTP/1.1\r\nHost: x\r\nX-Slow: " + b"a" * 4000
    start = time.monotonic()
    with socket.create_connection(("127.0.0.1", port), timeout=limit) as s:
        s.settimeout(pause)
        for sent, byte in enumerate(header):
            if time.monotonic() - start > limit:
                return -1, limit
            try:
                s.sendall(bytes([byte]))
                if s.recv(1024) == b"":  # closed by the server
                    return sent, time.monotonic() - start
            except TimeoutError:
                continue
            except (BrokenPipeError, ConnectionResetError):
                return sent, time.monotonic() - start
    return len(header), time.monotonic() - start


@pytest.mark.parametrize("workers", ["1", "2"])
def test_a_header_that_never_completes_is_cut_off(root, tmp_path, workers):
    server = Server(root, tmp_path / "log", "--header-timeout", "1.5", "--workers", workers)
    try:
        port = _port(server.ready())
        sent, after = _dribble(port, pause=0.1, limit=30.0)
        assert sent >= 0, "the slow header was held for 30 s"
        assert sent < 4000  # cut off before the header was done
        assert after >= 1.0  # not at once: the header had its time
        with socket.create_connection(("127.0.0.1", port), timeout=10) as s:  # idle too
            s.settimeout(30)
            assert s.recv(1024) == b""
        # an ordinary client is served, and may reuse its connection within the timeout
        with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
            for _ in range(2):
                s.sendall(b"GET /health HTTP/1.1\r\nHost: x\r\n\r\n")
                answer = s.recv(65536)
                assert answer.startswith(b"HTTP/1.1 200"), answer[:200]
                time.sleep(0.3)
    finally:
        code, _ = server.stop(signal.SIGTERM)
    assert code == 0


def test_serve_refuses_a_bad_header_timeout(root, capsys):
    from facecast.cli import main

    assert main(["serve", "--root", str(root), "--header-timeout", "0"]) == 2
    err = capsys.readouterr().err
    assert "--header-timeout" in err and len(err.strip().splitlines()) == 1


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS")


def _large_ued() -> bytes:
    """A UED of about 12 MB: the pc profile with 400,000 elements it does not know."""
    ued = ROOT_UED.read_bytes()
    end = ued.rindex(b"</")
    filler = b"".join(b"<x%d a='%d'>t</x%d>" % (k, k, k) for k in range(400_000))
    return ued[:end] + filler + ued[end:]


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs Linux /proc")
def test_the_memory_of_large_bodies_is_given_back(root, tmp_path):
    import aiohttp

    if not memory.can_release():
        pytest.skip("this C library has no malloc_trim (not glibc)")
    body = _large_ued()
    server = Server(root, tmp_path / "log", "--max-body", "16000000", "--timeout", "120",
                    "--threads", "2")
    try:
        url = server.ready()
        pid = server.proc.pid

        async def post_all() -> list[int]:
            async with aiohttp.ClientSession() as session:
                async def one() -> int:
                    async with session.post(url + "/items/a", data=body,
                                            headers={"Content-Type": "application/xml"},
                                            timeout=aiohttp.ClientTimeout(total=300)) as r:
                        await r.read()
                        return r.status
                return await asyncio.gather(*(one() for _ in range(5)))

        before = _rss_mb(pid)
        statuses = asyncio.run(post_all())
        assert statuses == [400] * 5  # unknown elements: not a valid UED
        deadline = time.monotonic() + 20
        while _rss_mb(pid) > before + 80 and time.monotonic() < deadline:
            time.sleep(0.2)
        after = _rss_mb(pid)
        # parsing one such body takes ~200 MB of native memory; without the trim, two
        # threads' arenas keep ~400 MB after the answers
        assert after <= before + 80, (before, after)
    finally:
        server.stop(signal.SIGTERM)

