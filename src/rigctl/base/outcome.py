"""Exit codes of every rigctl command (documented in README and docs/safety.md)."""

EXIT_OK = 0
"""The command or manoeuvre completed."""
EXIT_FAULT = 1
"""A manoeuvre was stopped by a fault or watchdog and ended in the safe state."""
EXIT_INVALID_INPUT = 2
"""Invalid input: a config, manoeuvre or scenario file, or a command-line argument (argparse also uses 2)."""
EXIT_ABORTED = 3
"""The operator aborted (Ctrl-C, SIGTERM, e-stop pressed by the operator)."""
EXIT_LOG_ERROR = 4
"""The manoeuvre completed but its run log could not be written completely (e.g. disk full): the summary's
``log_error`` says why. A fault (1) or an abort (3) in the same run keeps its own code."""
