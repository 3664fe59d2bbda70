"""The one exception type the command line turns into a clean error line."""


class HaloError(ValueError):
    """Bad input or a request the library cannot honour.

    The message names the problem in one line; ``halo`` prints it and exits non-zero.
    """
