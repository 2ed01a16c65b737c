"""The one exception type that reaches the user: a one-line message and an exit code."""


class BrdfxError(Exception):
    """A problem with the user's input (file, device, name), reported as one line.

    ``exit_code`` is 2 for unusable input; ``brdfx validate`` uses 1 for a readable but invalid artifact.
    """

    def __init__(self, message: str, exit_code: int = 2):
        super().__init__(message)
        self.exit_code = exit_code
