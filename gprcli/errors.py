"""The project's own exceptions. Library code raises them; only the CLI turns them into messages."""


class GprError(Exception):
    """Base class of every error gprcli raises on purpose."""


class InputError(GprError):
    """A user-supplied input (image, file, option) is missing, unreadable or malformed."""


class DataError(GprError):
    """A dataset file (ZInD JSON, partition) is malformed; the message names the file and the field."""


class GeometryError(GprError):
    """A geometric computation got input it cannot work with (too few points, degenerate polygon)."""


class RegistrationFailed(GprError):
    """Registration found no trustworthy pose; ``reason`` says why."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason
