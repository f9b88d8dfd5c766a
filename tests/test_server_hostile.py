"""The adaptation server against clients that misbehave (issue 17, section 0): a body that never
ends, a client that leaves mid-body, requests that are not HTTP, a value meant to be echoed.
Each gets a 4xx or nothing, never a 500 or a traceback in the log."""

from __future__ import annotations

import json
import logging
import socket
import time

import pytest

pytest.importorskip("aiohttp")


from facecast.adaptation import server as server_mod  # noqa: E402

TIMEOUT = 2.0


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    from facecast.cli import main
    from facecast.codec.fap_text import write_fap
    from tests.conftest import all_faps_sequence

    root = tmp_path_factory.mktemp("root")
    write_fap(all_faps_sequence(30), root / "a.fap")
    assert main(["encode", str(root / "a.fap"), "--scalable", "-o", str(root / "a.fba"),
                 "--gbsd", str(root / "a.gbsd.xml"), "-q"]) == 0
    app = server_mod.make_app(root, timeout=TIMEOUT)
    from tests.loopback import served as on_loopback

    with on_loopback(app) as port:
        yield port, root


@pytest.fixture(scope="module")
def port(served):
    return served[0]


def _exchange(port: int, data: bytes, *, pause: float = 0.0, close: bool = False,
              wait: float = 30.0) -> bytes:
    """Send raw bytes (then pause, or close at once) and read the answer until it closes."""
    with socket.create_connection(("127.0.0.1", port), timeout=wait) as s:
        s.sendall(data)
        if close:
            return b""
        time.sleep(pause)
        chunks = []
        try:
            while chunk := s.recv(65536):
                chunks.append(chunk)
                if b"\r\n\r\n" in b"".join(chunks) and not _wants_more(b"".join(chunks)):
                    break
        except (TimeoutError, ConnectionResetError):
            pass
        return b"".join(chunks)


def _wants_more(answer: bytes) -> bool:
    head, _, body = answer.partition(b"\r\n\r\n")
    for line in head.split(b"\r\n"):
        if line.lower().startswith(b"content-length:"):
            return len(body) < int(line.split(b":")[1])
    return False


def _status(answer: bytes) -> int:
    return int(answer.split(b" ", 2)[1])


def _no_error_logged(caplog) -> None:
    bad = [r for r in caplog.records if r.levelno >= logging.ERROR or r.exc_info]
    assert not bad, [r.getMessage() for r in bad]


POST = (b"POST /items/a HTTP/1.1\r\nHost: x\r\nContent-Type: application/xml\r\n"
        b"Content-Length: 5000\r\n\r\n<DIA>")


def test_a_body_that_never_ends_gets_408_within_the_time_limit(port, caplog):
    caplog.set_level(logging.INFO)
    answer = _exchange(port, POST, wait=TIMEOUT * 10)
    assert _status(answer) == 408
    assert b"did not arrive within" in answer
    _no_error_logged(caplog)


def test_a_client_leaving_mid_body_is_no_server_error(port, caplog):
    caplog.set_level(logging.INFO)
    _exchange(port, POST, close=True)
    deadline = time.monotonic() + TIMEOUT * 5
    while time.monotonic() < deadline and not any(
            "left before" in r.getMessage() for r in caplog.records):
        time.sleep(0.05)
    assert any("left before" in r.getMessage() for r in caplog.records)
    _no_error_logged(caplog)


@pytest.mark.parametrize("request_bytes", [
    b"GARBAGE \x00\x01 NOT HTTP\r\n\r\n",
    b"GET /items/a?context=pda HTTP/1.1\r\nHost: x\r\nX-Long: " + b"a" * 20000 + b"\r\n\r\n",
    b"GET /" + b"a" * 20000 + b" HTTP/1.1\r\nHost: x\r\n\r\n",
])
def test_requests_that_are_not_http_get_400_and_one_log_line(port, caplog, request_bytes):
    caplog.set_level(logging.INFO)
    answer = _exchange(port, request_bytes)
    assert _status(answer) == 400
    time.sleep(0.2)
    _no_error_logged(caplog)


def test_a_hostile_value_is_not_echoed_whole(port):
    """A schema error quoting the client's 60 KB attribute comes back cut short."""
    import urllib.error
    import urllib.request

    ued = (b"<DIA xmlns='urn:mpeg:mpeg21:2003:01-DIA-NS' "
           b"xmlns:xsi='http://www.w3.org/2001/XMLSchema-instance'>"
           b"<Description xsi:type='UsageEnvironmentType'>"
           b"<UsageEnvironmentProperty xsi:type='TerminalsType'><Terminal>"
           b"<TerminalCapability xsi:type='DisplaysType'><Display><DisplayCapability>"
           b"<Mode refreshRate='" + b"9x" * 30000 + b"'/>"
           b"</DisplayCapability></Display></TerminalCapability></Terminal>"
           b"</UsageEnvironmentProperty></Description></DIA>")
    req = urllib.request.Request(f"http://127.0.0.1:{port}/items/a", data=ued,
                                 headers={"Content-Type": "application/xml"})
    with pytest.raises(urllib.error.HTTPError) as info:
        urllib.request.urlopen(req, timeout=60)
    assert info.value.code == 400
    message = json.loads(info.value.read())["error"]
    assert len(message) <= server_mod.MAX_ERROR


def test_a_file_swapped_for_a_symlink_after_the_check_is_not_followed(served, tmp_path,
                                                                     monkeypatch):
    """The race the O_NOFOLLOW re-check closes: between the server's check of an item file
    (a regular file inside the root) and its open, the file becomes a symlink to a stream
    outside the root. The open must not follow it."""
    import os
    import shutil
    import urllib.error
    import urllib.request

    from facecast.cli import main
    from facecast.codec.fap_text import write_fap
    from tests.conftest import all_faps_sequence

    port, root = served
    shutil.copy(root / "a.fba", root / "race.fba")
    shutil.copy(root / "a.gbsd.xml", root / "race.gbsd.xml")
    # outside the root: another valid stream (the same layout, other values), with its gBSD
    write_fap(all_faps_sequence(30, seed=99), tmp_path / "secret.fap")
    assert main(["encode", str(tmp_path / "secret.fap"), "--scalable", "-o",
                 str(tmp_path / "secret.fba"), "--gbsd", str(tmp_path / "secret.gbsd.xml"),
                 "-q"]) == 0
    secret = (tmp_path / "secret.fba").read_bytes()
    target = str((root / "race.fba").resolve())
    real_open = os.open
    swapped = []

    def racing_open(path, flags, *args, **kw):
        if os.fspath(path) == target and not swapped:
            os.unlink(target)
            os.symlink(tmp_path / "secret.fba", target)
            swapped.append(True)
        return real_open(path, flags, *args, **kw)

    monkeypatch.setattr(os, "open", racing_open)
    with pytest.raises(urllib.error.HTTPError) as info:  # never an answer from the secret
        urllib.request.urlopen(f"http://127.0.0.1:{port}/items/race?context=pc&fps=full",
                               timeout=60)
    assert swapped, "the server never opened the item file"
    assert info.value.code == 404, info.value.read()  # the item is gone, as it now is
    assert secret  # (the stream a followed link would have served)
