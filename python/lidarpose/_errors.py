"""The exceptions of lidarpose. Each carries the library's status (the C header's
``lidarpose_status`` value, 0 for a file error) and its name."""


class Error(Exception):
    """The base class of every lidarpose error."""

    def __init__(self, message: str, status: int = 0, status_name: str = ""):
        super().__init__(message)
        self.status = status
        self.status_name = status_name


class InitError(Error):
    """The engine could not be made: a bad model file or configuration."""


class StepError(Error):
    """A scan was refused (empty, too large, no valid point, time going backwards, ...).
    The engine is left as it was before the scan and takes the next one."""


class IoError(Error):
    """A file could not be read or written (missing, truncated, corrupt)."""
