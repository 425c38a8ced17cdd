"""One module per `occugrid` subcommand: `occugrid run` lives in `run.py`, and so on.

Each module has `register(subparsers)`, which adds its parser and sets `func` to a function
taking the parsed arguments and returning the exit status.
"""
