"""Optional dependencies: a missing extra is one clear line naming the pip command."""

from __future__ import annotations

import sys

import pytest

from facecast.errors import FacecastError
from facecast.extras import EXTRAS, MissingExtraError, require


@pytest.mark.parametrize("module, extra", [("aiohttp", "server"), ("pygame", "window"),
                                           ("aiohttp.web", "server")])
def test_a_missing_extra_names_its_pip_command(monkeypatch, module, extra):
    for name in [m for m in sys.modules if m.startswith(module.split(".")[0] + ".")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, module.split(".")[0], None)
    with pytest.raises(MissingExtraError) as info:
        require(module)
    assert isinstance(info.value, FacecastError)
    assert f'pip install "facecast[{extra}]"' in str(info.value)
    assert "\n" not in str(info.value)


def test_an_installed_extra_is_returned():
    import json

    assert require("json") is json


def test_every_extra_is_declared_in_pyproject():
    import tomllib
    from pathlib import Path

    project = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())
    extras = project["project"]["optional-dependencies"]
    for module, (extra, _feature) in EXTRAS.items():
        assert any(req.startswith(module) for req in extras[extra]), (module, extra)
        assert any("facecast[" in req and extra in req for req in extras["test"]), extra
    core = " ".join(project["project"]["dependencies"])
    assert not any(module in core for module in EXTRAS)


@pytest.mark.parametrize("blocked, argv, extra", [
    ("aiohttp", ["serve", "--root", ".", "--port", "0"], "server"),
    ("aiohttp", ["fetch", "http://127.0.0.1:9/items/x", "--context", "pc", "-o", "{out}"],
     "server"),
])
def test_commands_without_their_extra_say_one_line(tmp_path, blocked, argv, extra):
    import subprocess
    from pathlib import Path

    out = tmp_path / "never.fba"
    argv = [a.replace("{out}", str(out)) for a in argv]
    script = (f"import sys; sys.modules[{blocked!r}] = None\n"
              "from facecast.cli import main\n"
              f"sys.exit(main({argv!r}))\n")
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                            cwd=Path(__file__).resolve().parents[1], timeout=120)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and f'pip install "facecast[{extra}]"' in lines[0], result.stderr
    assert not out.exists()


def test_play_without_pygame_says_so_before_anything_else(tmp_path, monkeypatch, capsys):
    import facecast.player.window as window
    from facecast.cli import main

    monkeypatch.setattr(window, "display_available", lambda: True)
    monkeypatch.setitem(sys.modules, "pygame", None)
    assert main(["play", "absent.fap", "--face", "absent.xml"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert 'pip install "facecast[window]"' in captured.err
