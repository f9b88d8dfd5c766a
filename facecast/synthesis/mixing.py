"""Mixing synthesis tracks with region ownership: each face region takes one track's values,
and the other tracks act on its FAPs only where data/regions.csv gives a blend rule.

The rule for FAP j in frame k, with the tracks in preference order (the owner of j's region
first, then the others in input order):

- the base is the first track that has FAP j in frame k (the owner, unless the owner's
  mask leaves FAP j out there: a track says nothing about a FAP it does not send);
- blend ``owner``: the result is the base value, untouched by any other track;
- blend ``add S``: base + S x (the sum of the other present tracks' values), clamped to the
  FAP's default coding range (0..i_range for a unidirectional FAP, +-i_range otherwise);
- blend ``close T``: closures combine, r = a + b - a*b/T for each other present value b
  (1 - r/T = (1 - a/T)(1 - b/T), so the order does not matter and full closure stays full),
  clamped the same way;
- FAP 1 and FAP 2 (their fields) come whole from the base track of that frame.

Tracks are taken at the first track's frame rate (others resampled, counted from their first
frame); the mix lasts as long as the longest, and a track says nothing after its last frame.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from facecast.errors import FacecastError, OptionError
from facecast.model.fap_sequence import N_EXPRESSION_FIELDS, N_VISEME_FIELDS, FapSequence
from facecast.mpeg4.faps import FAPS, I_RANGES, NUM_FAPS
from facecast.synthesis.regions import fap_blend, region, regions

__all__ = ["aligned", "fap_owners", "mix", "ownership"]


def aligned(tracks: Sequence[FapSequence]) -> list[FapSequence]:
    """The tracks at the first one's frame rate, numbered from 0 (others resampled)."""
    if not tracks:
        raise FacecastError("mix needs at least one track")
    fps = tracks[0].fps
    out = []
    for t in tracks:
        if not isinstance(t, FapSequence):
            raise FacecastError(f"mix takes FapSequence tracks, not {type(t).__name__}")
        contiguous = np.array_equal(t.frame_numbers, np.arange(t.n_frames))
        out.append(t if t.fps == fps and contiguous else t.resample(fps))
    return out


def _drives(track: FapSequence, faps: tuple[int, ...]) -> bool:
    return bool(track.mask[:, np.array(faps) - 1].any())


def ownership(tracks: Sequence[FapSequence],
              own: Mapping[str, int] | None = None) -> dict[str, int]:
    """Region name -> index of the track that owns it: as ``own`` says, else by the region's
    role (data/regions.csv): the first track carrying FAP 1 (speech) or FAP 2 (expression)
    if it drives the region, else the first track that drives it (0 when none does)."""
    if not tracks:
        raise FacecastError("mix needs at least one track")
    chosen: dict[str, int] = {}
    for name, index in (own or {}).items():
        try:
            key = region(name).name
        except FacecastError as exc:
            raise OptionError("own", str(exc), str(name)) from None
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or not (
                0 <= int(index) < len(tracks)):
            raise OptionError("own", f"the track for {key} must be one of the {len(tracks)} "
                              f"given (0..{len(tracks) - 1}), not {index!r}", str(name))
        chosen[key] = int(index)
    carriers = {"speech": next((k for k, t in enumerate(tracks) if t.mask[:, 0].any()), None),
                "expression": next((k for k, t in enumerate(tracks) if t.mask[:, 1].any()),
                                   None),
                "any": None}
    out: dict[str, int] = {}
    for r in regions():
        if r.name in chosen:
            out[r.name] = chosen[r.name]
            continue
        by_role = carriers[r.role]
        if by_role is not None and _drives(tracks[by_role], r.faps):
            out[r.name] = by_role
        else:
            out[r.name] = next((k for k, t in enumerate(tracks) if _drives(t, r.faps)), 0)
    return out


def fap_owners(owners: Mapping[str, int]) -> np.ndarray:
    """68 track indices: the owner of each FAP's region, from ``ownership``'s answer."""
    out = np.zeros(NUM_FAPS, dtype=np.int64)
    for r in regions():
        out[np.array(r.faps) - 1] = owners[r.name]
    return out


def _clamp(values: np.ndarray, cols: np.ndarray) -> np.ndarray:
    top = I_RANGES[cols].astype(np.float64)
    bottom = np.array([0.0 if FAPS[c].bidirectional is False else -top[i]
                       for i, c in enumerate(cols)])
    return np.clip(values, bottom, top)


def mix(tracks: list[FapSequence], own: dict[str, int] | None = None) -> FapSequence:
    """One sequence from several tracks, each region from its owner (``own``: region name ->
    track index; regions left out are owned as ``ownership`` says), with the blend rules of
    data/regions.csv where tracks meet (this module's docstring)."""
    tracks = aligned(tracks)
    owners = fap_owners(ownership(tracks, own))
    n_tracks = len(tracks)
    n = max(t.n_frames for t in tracks)
    fps = tracks[0].fps
    values = np.zeros((n_tracks, n, NUM_FAPS))
    mask = np.zeros((n_tracks, n, NUM_FAPS), dtype=bool)
    for k, t in enumerate(tracks):
        values[k, :t.n_frames], mask[k, :t.n_frames] = t.values, t.mask
    # pref[p, j]: the p-th track in FAP j's preference order (its owner, then input order);
    # rank[k, j]: track k's place in it.
    order = np.arange(n_tracks)
    pref = np.stack([np.concatenate(([o], order[order != o])) for o in range(n_tracks)])
    pref = pref[owners].T  # (tracks, 68)
    rank = np.argsort(pref, axis=0)
    # base[f, j]: the track FAP j's value comes from in frame f, the first present in its
    # preference order (the owner where nothing is present)
    own_present = mask[owners, :, np.arange(NUM_FAPS)].T
    base = np.broadcast_to(owners, (n, NUM_FAPS))
    for k in range(n_tracks - 1, -1, -1):
        base = np.where(mask[k] & (owners != k), k, base)
    base = np.where(own_present, owners, base)
    present = mask.any(axis=0)
    out = np.take_along_axis(values, base[None], 0)[0]
    blends = [fap_blend(j + 1) for j in range(NUM_FAPS)]
    add = np.array([j for j, b in enumerate(blends) if b.kind == "add"], dtype=np.int64)
    close = np.array([j for j, b in enumerate(blends) if b.kind == "close"], dtype=np.int64)
    if n_tracks > 1 and (add.size or close.size):
        out = _blend(out, values, mask, pref, rank, base, blends, add, close)
    out = np.where(present, out, 0.0)
    vis = np.zeros((n, N_VISEME_FIELDS), dtype=np.int64)
    exp = np.zeros((n, N_EXPRESSION_FIELDS), dtype=np.int64)
    for k, t in enumerate(tracks):
        m = t.n_frames
        vis[:m][base[:m, 0] == k] = t.visemes[base[:m, 0] == k]
        exp[:m][base[:m, 1] == k] = t.expressions[base[:m, 1] == k]
    return FapSequence(out, present, fps, "mix", visemes=vis, expressions=exp,
                       version=tracks[0].version)


def _blend(out: np.ndarray, values: np.ndarray, mask: np.ndarray, pref: np.ndarray,
           rank: np.ndarray, base: np.ndarray, blends: list, add: np.ndarray,
           close: np.ndarray) -> np.ndarray:
    """The ``add`` and ``close`` columns of ``out`` with the other present tracks' values
    blended in, taken in each FAP's preference order."""
    cols = np.concatenate([add, close])
    frames = np.arange(values.shape[1])[None, :, None]
    picks = pref[:, cols][:, None, :]
    pv = values[picks, frames, cols[None, None, :]]  # (tracks, frames, cols), in pref order
    pm = mask[picks, frames, cols[None, None, :]]
    first = np.take_along_axis(rank[:, cols], base[:, cols], 0)  # the base's place
    guests = pm & (np.arange(len(pref))[:, None, None] != first[None])
    out = out.copy()
    na = len(add)
    if na:
        scale = np.array([blends[j].amount for j in add])
        extra = np.where(guests[:, :, :na], pv[:, :, :na], 0.0).sum(axis=0)
        out[:, add] = _clamp(out[:, add] + scale * extra, add)
    if len(close):
        full = np.array([blends[j].amount for j in close])
        r = out[:, close]
        for p in range(len(pref)):
            b = np.where(guests[p][:, na:], pv[p][:, na:], 0.0)
            r = r + b - r * b / full
        out[:, close] = _clamp(r, close)
    return out
