"""The one exception the command line turns into a one-line message."""


class ConfigError(ValueError):
    """Bad user input (config key, value, env id, checkpoint): reported as one line, exit code 2."""
