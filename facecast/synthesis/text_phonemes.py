"""English text to timed ARPAbet phonemes: pronunciation, pauses and a duration model.

**Words.** Numbers, money, times and ordinals are read by :mod:`facecast.synthesis.numbers`;
a few symbols (& + = @ %) and abbreviations (Mr. Dr. St. ...) by the tables below. Each word
is looked up in the CMU pronouncing dictionary (the first of its pronunciations); a word
missing there is tried without a possessive or plural ``'s``, an all-capital word of up to five
letters is spelled letter by letter, and anything else goes to espeak-ng where it is installed
(:func:`facecast.synthesis.espeak.espeak_words`) and to the letter-to-sound rules
(:mod:`facecast.synthesis.lts`) where it is not.

**Pauses.** Punctuation makes silences (``sil``) of the lengths in ``data/pauses.csv``; every
text starts with a short silence and ends with one. Hyphens inside words and apostrophes make
no pause.

**Durations.** Klatt's model (1979): each phoneme has an inherent and a minimum duration
(``data/durations.csv``) and DUR = MIN + (INH - MIN) x P, where P is the product of the factors
of the rules that apply (after Klatt's rules, simplified):

1. a vowel outside the phrase-final syllable: 0.6 (phrase-final lengthening, seen from the
   other side: the last syllable before a pause keeps its full length);
2. a vowel outside the word-final syllable: 0.85;
3. a vowel in a word of more than one syllable: 0.8;
4. a consonant that does not begin its word: 0.85;
5. an unstressed vowel: 0.5 (secondary stress: 0.75); a consonant before an unstressed vowel
   in its word: 0.7;
6. a vowel followed in its word by a voiceless consonant: 0.7;
7. a consonant next to another consonant in its word: 0.7;
8. a consonant after the last vowel of the phrase (phrase-final coda): 1.4.

The durations (pauses too) are then scaled by :data:`MODEL_WPM` / rate, so the text is spoken
at ``rate_wpm`` words per minute on average (:data:`MODEL_WPM` is the rate the unscaled model
speaks running English at, measured on the passage in the tests), and no phoneme is shorter
than :data:`SHORTEST`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from functools import cache

from facecast.errors import FileLocatedError, OptionError
from facecast.synthesis import espeak, lts
from facecast.synthesis.numbers import NUMBER, number_words
from facecast.synthesis.phone_set import cmudict_file, data_rows, phonemes, vowels
from facecast.synthesis.phonemes import SILENCE, TimedPhoneme

#: The rate (words per minute) at which the unscaled duration model speaks running English.
MODEL_WPM = 179.0
#: The shortest phoneme, seconds, at any rate.
SHORTEST = 0.02
#: The speaking rates accepted, words per minute.
RATE_RANGE = (40.0, 600.0)
#: Words written with symbols, read as these words.
SYMBOL_WORDS = {"&": "and", "+": "plus", "=": "equals", "@": "at", "%": "percent"}
#: Abbreviations read in full when followed by a full stop (which then makes no pause).
ABBREVIATIONS = {"mr": "mister", "mrs": "missus", "ms": "miz", "dr": "doctor", "st": "saint",
                 "jr": "junior", "sr": "senior", "prof": "professor", "vs": "versus",
                 "etc": "et cetera", "no": "number", "mt": "mount"}
#: Consonants without voice (rule 6).
VOICELESS = frozenset("P T K CH F TH S SH HH".split())

#: A line of cmudict.dict: the word (not a "word(2)" variant) and its phonemes, to a comment.
_ENTRY = re.compile(r"^([^\s(]+)[ \t]+([^\n#]*)", re.MULTILINE)

_TOKEN = re.compile(
    r"(?P<number>" + NUMBER.pattern + r")"
    r"|(?P<word>[^\W\d_]+(?:['’][^\W\d_]+)*)"
    r"|(?P<ellipsis>\.\.\.+|…)"
    r"|(?P<dash>\s-{1,2}\s|--|—|–)"
    r"|(?P<mark>[,;:.!?()])"
    r"|(?P<symbol>[&+=@%])"
    r"|(?P<space>\s+)"
    r"|(?P<other>.)", re.IGNORECASE)


class TextError(FileLocatedError):
    """A text that cannot be spoken (empty, or with no word in it)."""


@dataclass
class _Word:
    spoken: str
    phones: list[str]


@dataclass
class _Phrase:
    words: list[_Word] = field(default_factory=list)
    pause: float = 0.0


@cache
def dictionary() -> dict[str, str]:
    """The CMU pronouncing dictionary (read once a process): lower-case word -> its first
    pronunciation, as the file spells it (phonemes between spaces; :func:`lookup` splits)."""
    text = cmudict_file("cmudict.dict").read_bytes().decode("utf-8", "replace")
    # "word PH O N Z # comment"; variants are "word(2) ..." and are left out
    entries = _ENTRY.findall(text)
    return dict(reversed(entries))  # the first of a repeated word wins


def lookup(word: str) -> tuple[str, ...] | None:
    """The first pronunciation of a lower-case word in the CMU dictionary, or None."""
    spelled = dictionary().get(word)
    return tuple(spelled.split()) if spelled is not None and spelled.strip() else None


@cache
def pauses() -> dict[str, float]:
    """Punctuation mark (and 'start', 'end') -> its pause in seconds at the model's rate."""
    return {row["mark"]: float(row["seconds"]) for row in data_rows("pauses")}


@cache
def durations() -> dict[str, tuple[float, float]]:
    """ARPAbet phoneme (AH0, ER0 for the reduced vowels) -> (inherent, minimum) seconds."""
    return {row["phone"]: (float(row["inherent_ms"]) / 1000, float(row["minimum_ms"]) / 1000)
            for row in data_rows("durations")}


def _plural(phones: tuple[str, ...]) -> list[str]:
    last = phones[-1].rstrip("012")
    if last in ("S", "Z", "SH", "ZH", "CH", "JH"):
        return [*phones, "IH0", "Z"]
    return [*phones, "S" if last in VOICELESS else "Z"]


def _known(word: str) -> list[str] | None:
    low = word.lower().replace("’", "'")
    phones = lookup(low)
    if phones is not None:
        return list(phones)
    for suffix in ("'s", "s'", "s"):
        stem = low[: -len(suffix)]
        if low.endswith(suffix) and (suffix != "s" or len(stem) > 2) \
                and (found := lookup(stem)) is not None:
            return _plural(found)
    if word.isupper() and word.isalpha() and len(word) <= 5:
        letters = [lookup(c.lower()) for c in word]
        if all(p is not None for p in letters):
            return [p for one in letters if one is not None for p in one]
    return None


def pronounce(words: list[str], use_espeak: bool | None = None) -> list[list[str]]:
    """ARPAbet phonemes for each word: the CMU dictionary, then espeak-ng (if ``use_espeak``
    is not False and it is installed), then the letter-to-sound rules."""
    found = [_known(w) for w in words]
    missing = [w for w, f in zip(words, found, strict=True) if f is None]
    spoken: dict[str, list[str]] = {}
    if missing and use_espeak is not False:
        spoken = espeak.espeak_words(missing)
    out = []
    for word, phones in zip(words, found, strict=True):
        if phones is None:
            phones = spoken.get(word) or lts.letter_to_sound(word)
        out.append(phones)
    return out


def _phrases(text: str, use_espeak: bool | None) -> list[_Phrase]:
    tokens = [(m.lastgroup, m.group()) for m in _TOKEN.finditer(text)]
    phrases = [_Phrase()]
    words: list[tuple[str, _Phrase]] = []  # (word to pronounce, its phrase)
    skip_stop = False
    for at, (kind, token) in enumerate(tokens):
        phrase = phrases[-1]
        has_words = bool(words) and words[-1][1] is phrase
        if kind == "number":
            words += [(w, phrase) for w in number_words(token)]
        elif kind == "word":
            nxt = tokens[at + 1][1] if at + 1 < len(tokens) else ""
            if token.lower() in ABBREVIATIONS and nxt == ".":
                words += [(w, phrase) for w in ABBREVIATIONS[token.lower()].split()]
                skip_stop = True
                continue
            words.append((token, phrase))
        elif kind == "symbol":
            words.append((SYMBOL_WORDS[token], phrase))
        elif kind in ("mark", "ellipsis", "dash"):
            if skip_stop and token == ".":
                skip_stop = False
                continue
            mark = {"ellipsis": "…", "dash": "-"}.get(kind, token.strip())
            if mark == "-" and token.strip() in ("—", "–"):
                mark = token.strip()
            length = pauses()[mark]
            if has_words:
                phrase.pause = max(phrase.pause, length)
                phrases.append(_Phrase())
            elif len(phrases) > 1:  # a run of marks: the longest pause
                phrases[-2].pause = max(phrases[-2].pause, length)
        skip_stop = False
    spelled = pronounce([w for w, _ in words], use_espeak)
    for (word, phrase), phones in zip(words, spelled, strict=True):
        if phones:
            phrase.words.append(_Word(word, phones))
    return [p for p in phrases if p.words]


def phoneme_seconds(phone: str, factor: float) -> float:
    """Klatt's DUR = MIN + (INH - MIN) x factor for one phoneme, in seconds (model rate)."""
    table = durations()
    base = phone.rstrip("012")
    key = f"{base}0" if phone.endswith("0") and f"{base}0" in table else base
    inherent, minimum = table[key]
    return minimum + (inherent - minimum) * factor


def word_seconds(phones: tuple[str, ...] | list[str], last_word: bool) -> list[float]:
    """The model-rate duration of each phoneme of a word (ARPAbet phonemes of the set), the
    phrase's last word or not: Klatt's DUR with the factors of the rules above."""
    vowel_set = vowels()
    bases = [p.rstrip("012") for p in phones]
    is_vowel = [b in vowel_set for b in bases]
    n = len(phones)
    nuclei = [i for i in range(n) if is_vowel[i]]
    last_nucleus = nuclei[-1] if nuclei else -1
    # the stress digit of the first vowel after each place ('' where none follows)
    next_vowel_stress = [""] * n
    following = ""
    for i in range(n - 1, -1, -1):
        next_vowel_stress[i] = following
        if is_vowel[i]:
            following = phones[i][-1:] or "1"
    out = []
    for at, phone in enumerate(phones):
        factor = 1.0
        if is_vowel[at]:
            stress = phone[-1] if phone[-1] in "012" else "1"
            if not (last_word and at >= last_nucleus):  # rule 1
                factor *= 0.6
            if at != last_nucleus:  # rule 2
                factor *= 0.85
            if len(nuclei) > 1:  # rule 3
                factor *= 0.8
            factor *= {"0": 0.5, "2": 0.75}.get(stress, 1.0)  # rule 5
            if at + 1 < n and bases[at + 1] in VOICELESS:  # rule 6
                factor *= 0.7
        else:
            if at > 0:  # rule 4
                factor *= 0.85
            if next_vowel_stress[at] == "0":  # rule 5
                factor *= 0.7
            if (at > 0 and not is_vowel[at - 1]) or (at + 1 < n and not is_vowel[at + 1]):
                factor *= 0.7  # rule 7
            if last_word and at > last_nucleus >= 0:  # rule 8
                factor *= 1.4
        out.append(phoneme_seconds(phone, factor))
    return out


def text_phonemes(text: str, rate_wpm: float = 165.0, *, use_espeak: bool | None = None
                  ) -> list[TimedPhoneme]:
    """Timed ARPAbet phonemes for English text spoken at ``rate_wpm`` words per minute,
    starting and ending with silence (``use_espeak=False`` keeps espeak-ng out of it)."""
    if isinstance(rate_wpm, bool) or not isinstance(rate_wpm, (int, float)) \
            or not math.isfinite(rate_wpm) or not RATE_RANGE[0] <= rate_wpm <= RATE_RANGE[1]:
        raise OptionError("rate", f"must be {RATE_RANGE[0]:g} to {RATE_RANGE[1]:g} words per "
                          "minute", str(rate_wpm))
    if not text.strip():
        raise TextError("empty text: nothing to speak")
    phrases = _phrases(text, use_espeak)
    if not phrases:
        raise TextError("no words to speak in the text")
    scale = MODEL_WPM / rate_wpm
    table = pauses()
    out: list[TimedPhoneme] = []
    clock = 0.0

    def add(phone: str, seconds: float, word: str | None) -> None:
        nonlocal clock
        seconds = max(seconds * scale, SHORTEST)
        out.append(TimedPhoneme(phone, round(clock, 6), round(clock + seconds, 6), word))
        clock += seconds

    add(SILENCE, table["start"], None)
    for number, phrase in enumerate(phrases):
        for k, word in enumerate(phrase.words):
            phones = tuple(word.phones)
            for phone in phones:
                if phone.rstrip("012") not in phonemes():
                    raise TextError(f"word {word.spoken!r}: phoneme {phone!r} outside the "
                                    "ARPAbet set")
            for phone, seconds in zip(phones, word_seconds(phones, k == len(phrase.words) - 1),
                                      strict=True):
                add(phone, seconds, word.spoken)
        last = number == len(phrases) - 1
        pause = max(phrase.pause, table["end"]) if last else phrase.pause
        if pause > 0:
            add(SILENCE, pause, None)
    return out
