"""The adaptation server with Digital Items: a client asking with a profile gets the face at
its mesh level and the animation at its levels and rate, the same bytes as adapting the item
locally with one decision; the FAP-stream items keep their behaviour."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("aiohttp")


from facecast.adaptation import server as server_mod  # noqa: E402
from facecast.adaptation.client import FetchError, fetch, fetch_item  # noqa: E402
from facecast.adaptation.didl import read_item  # noqa: E402
from facecast.adaptation.joint import adapt_item  # noqa: E402
from facecast.cli import main  # noqa: E402


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    from tests.didl_faces import write_streams

    folder = tmp_path_factory.mktemp("root")
    write_streams(folder)
    assert main(["package", str(folder / "face.fdp"), str(folder / "anim.fba"), "-o",
                 str(folder / "talk.didl.xml"), "-q"]) == 0
    return folder


@pytest.fixture(scope="module")
def url(root):
    app = server_mod.make_app(root, timeout=60.0)
    from tests.loopback import served as on_loopback

    with on_loopback(app) as port:
        yield f"http://127.0.0.1:{port}"


@pytest.mark.parametrize("profile", ["pc", "phone-svg"])
def test_a_client_gets_the_face_and_the_animation_of_one_decision(root, url, profile):
    face, animation, decision = fetch_item(f"{url}/items/talk", profile, timeout=60)
    local = adapt_item(read_item(root / "talk.didl.xml"), root, profile)
    assert face == local.face and animation == local.animation
    assert decision == json.loads(json.dumps(local.summary()))
    assert decision["mesh_level"] == local.summary()["mesh_level"]


def test_items_list_digital_items_and_a_stream_item_has_no_face(root, url):
    import urllib.request

    with urllib.request.urlopen(f"{url}/items", timeout=60) as r:
        listing = json.loads(r.read())
    talk = next(i for i in listing if i["name"] == "talk")
    assert talk["kind"] == "didl" and talk["levels"] == 3 and talk["frames"] == 100
    # a FAP-stream item beside it is served as before, and has no face
    (root / "plain.fba").write_bytes((root / "anim.fba").read_bytes())
    (root / "plain.gbsd.xml").write_bytes((root / "anim.gbsd.xml").read_bytes())
    data, decision = fetch(f"{url}/items/plain", "pc", timeout=60)
    assert data and "mesh_level" not in decision
    with pytest.raises(FetchError, match="no face") as info:
        fetch(f"{url}/items/plain", "pc", part="face", timeout=60)
    assert info.value.status == 404


def test_fetch_face_writes_both_streams_of_one_decision(root, url, tmp_path, capsys):
    face, anim = tmp_path / "face.fdp", tmp_path / "anim.fba"
    assert main(["fetch", f"{url}/items/talk", "--context", "pda", "-o", str(anim), "--face",
                 str(face), "--timeout", "60"]) == 0
    local = adapt_item(read_item(root / "talk.didl.xml"), root, "pda")
    assert face.read_bytes() == local.face and anim.read_bytes() == local.animation
    said = capsys.readouterr().out
    assert f"mesh level {local.summary()['mesh_level']}" in said
    # a FAP-stream item has no face: an error with the reason, and neither file is written
    (root / "plain.fba").write_bytes((root / "anim.fba").read_bytes())
    (root / "plain.gbsd.xml").write_bytes((root / "anim.gbsd.xml").read_bytes())
    face2, anim2 = tmp_path / "f2.fdp", tmp_path / "a2.fba"
    assert main(["fetch", f"{url}/items/plain", "--context", "pc", "-o", str(anim2), "--face",
                 str(face2), "--timeout", "60"]) == 2
    assert "no face" in capsys.readouterr().err
    assert not face2.exists() and not anim2.exists()
