"""The one error extraction raises."""


class ExtractionError(ValueError):
    """The scene cannot be rendered; the message is written for the user."""
