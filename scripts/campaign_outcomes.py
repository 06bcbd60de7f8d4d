"""The outcomes of a campaign that lose the capture: capture_lost() in
include/tethersim/campaign/campaign.hpp, the README's campaign section. One
list for every plot script."""
LOST_OUTCOMES = ("slack_after_capture", "collision", "rupture", "attachment_lost")


def lost_codes(names):
    """The outcome codes among `names` (a campaign file's outcome names, in code order) that lose the capture."""
    return [names.index(n) for n in LOST_OUTCOMES if n in names]
