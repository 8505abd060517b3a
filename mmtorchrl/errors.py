"""The one user-input error: every layer raises it, the command line turns it into one line."""


class ConfigError(ValueError):
    """A bad user-facing value: the message is one line naming the field and what is allowed."""


def shown(value, limit: int = 200) -> str:
    """repr(value) for a ConfigError message, a long one cut (a 10 000-character value stays one short line)."""
    text = repr(value)
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"
