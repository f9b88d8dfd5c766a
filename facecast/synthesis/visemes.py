"""Phonemes to MPEG-4 visemes, and each viseme's lip, jaw and tongue target as low-level FAPs.

One data table here, ``data/phoneme_visemes.csv`` (ARPAbet and IPA to the visemes of FAP 1,
the chapter's consonant groups). The target FAP values of visemes 0..14, with each row's
derivation, are the animation layer's table (``facecast/animation/data/viseme_faps.csv``, read
through :mod:`facecast.animation.high_level`), the one FAP 1 expands through: ``viseme_targets``
and ``viseme_derivations`` are that module's. The viseme numbers of the phonemes the standard
lists come from the standard's own table (:mod:`facecast.mpeg4.visemes`); only the others are
ours.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from functools import cache, lru_cache
from importlib import resources

from facecast.animation.high_level import viseme_derivations, viseme_faps, viseme_targets
from facecast.errors import FacecastError
from facecast.mpeg4.visemes import viseme_for_phoneme

__all__ = ["NEXT", "PhonemeVisemes", "arpabet_of", "driven_faps", "phoneme_table",
           "phoneme_visemes", "viseme_derivations", "viseme_targets"]

#: The pseudo-target of HH: the next vowel's mouth.
NEXT = -1


@dataclass(frozen=True)
class PhonemeVisemes:
    """One ARPAbet phoneme: its IPA, viseme target(s) in order, consonant group and kind."""

    arpabet: str
    ipa: tuple[str, ...]
    visemes: tuple[int, ...]
    group: int | None
    kind: str  # 'silence', 'consonant', 'vowel' or 'diphthong'


def _table(name: str) -> list[dict[str, str]]:
    text = resources.files("facecast.synthesis").joinpath("data", name).read_text("utf-8")
    return list(csv.DictReader(line for line in text.splitlines() if not line.startswith("#")))


def _visemes(row: dict[str, str]) -> tuple[int, ...]:
    if row["mpeg4"].strip():
        return tuple(viseme_for_phoneme(s).number for s in row["mpeg4"].split())
    spec = row["viseme"].strip()
    if spec == "next":
        return (NEXT,)
    return tuple(int(v) for v in spec.split())


@cache
def phoneme_table() -> dict[str, PhonemeVisemes]:
    """Every ARPAbet phoneme (stress digits stripped, upper case; 'sil', 'sp') by name."""
    out = {}
    for row in _table("phoneme_visemes.csv"):
        group = row["group"].strip()
        out[row["arpabet"]] = PhonemeVisemes(row["arpabet"], tuple(row["ipa"].split()),
                                             _visemes(row), int(group) if group else None,
                                             row["kind"])
    return out


@cache
def _ipa_index() -> dict[str, str]:
    out: dict[str, str] = {}
    for p in phoneme_table().values():
        if p.ipa:
            out.setdefault("".join(p.ipa), p.arpabet)
    out.update({"ə": "AH", "ɚ": "ER", "ɐ": "AH", "r": "R", "g": "G", "ɒ": "AO", "e": "EY",
                "o": "OW", "ɜ": "ER", "ɾ": "T", "ʔ": "T"})
    return out


def arpabet_of(phone: str) -> str:
    """The table's spelling of a phoneme given in ARPAbet (any case, stress digit allowed),
    the silence names, or IPA; FacecastError for one outside the set."""
    text = phone.strip()
    table = phoneme_table()
    if text.lower() in ("sil", "sp", "", "spn", "<sil>", "#"):
        return "sil" if text.lower() != "sp" else "sp"
    base = text.rstrip("012").upper()
    if base in table:
        return base
    ipa = _ipa_index().get(text.replace("ː", "").replace("ˈ", "").replace("ˌ", ""))
    if ipa is not None:
        return ipa
    raise FacecastError(f"unknown phoneme {phone!r} (expected ARPAbet such as AA1, P, sil, "
                        "or IPA)")


@lru_cache(maxsize=4096)
def phoneme_visemes(phone: str) -> PhonemeVisemes:
    """The row of a phoneme (ARPAbet or IPA, see arpabet_of)."""
    return phoneme_table()[arpabet_of(phone)]


def driven_faps() -> tuple[int, ...]:
    """The FAP numbers the viseme table drives (its columns), in order."""
    return viseme_faps()
