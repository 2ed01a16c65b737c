"""One module per ``brdfx`` subcommand: ``configure(parser)`` and ``run(args) -> int``."""
