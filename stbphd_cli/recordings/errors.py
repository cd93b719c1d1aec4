"""The error every recording problem raises (readers.py, orientation.py)."""


class RecordingError(ValueError):
    """A recording that cannot be used; the message names the file, problem and place."""
