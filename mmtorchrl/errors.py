"""The one user-input error: every layer raises it, the command line turns it into one line."""


class ConfigError(ValueError):
    """A bad user-facing value: the message is one line naming the field and what is allowed."""
