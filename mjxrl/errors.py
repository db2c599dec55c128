"""The errors a user acts on, apart from the command line that reports them: the library raises them,
`mjxrl.cli.main` prints each as one line (exit status 2, or 130/143 for an interrupt)."""


class UsageError(ValueError):
    """Input a user must change; the message is one line."""


class Interrupted(Exception):
    """Ctrl-C (SIGINT) or a scheduler's SIGTERM, handled: the message says what was kept and how to go on."""


RESUME_HINT = "resume=true continues from the newest checkpoint"  # the tail of every distributed failure's line
