"""The outcomes of a campaign that lose the capture: the campaign's loss
criterion ([campaign] loss, the README's campaign section), as its file
records it in /statistics/ARM/loss (attribute lost_outcomes). One reading for
every plot script."""

# The default criterion's: what a file written before lost_outcomes was recorded counts lost.
DEFAULT_LOST_OUTCOMES = ("slack_after_capture", "collision", "rupture", "attachment_lost")


def _text(v):
    return v.decode() if isinstance(v, bytes) else str(v)


def lost_outcomes(f, arm):
    """The outcome names that lose the capture in arm `arm` of campaign file `f` (an open h5py.File)."""
    g = f.get(f"statistics/{arm}/loss")
    if g is None or "lost_outcomes" not in g.attrs:
        return DEFAULT_LOST_OUTCOMES
    return tuple(n for n in _text(g.attrs["lost_outcomes"]).split(",") if n)


def lost_codes(names, lost=DEFAULT_LOST_OUTCOMES):
    """The outcome codes among `names` (a campaign file's outcome names, in code order) that are in `lost`."""
    return [names.index(n) for n in lost if n in names]
