"""The ``evaluate`` node: a tracker scored live against the take playback plays."""
