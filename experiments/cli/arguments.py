"""What the commands share: the error line a user's mistake gets, and the argument types."""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys


def user_error(message: object) -> int:
    """Reports a user's mistake (bad input, a missing folder) on stderr; the exit status 2."""
    print(f"occbench: error: {message}", file=sys.stderr)
    return 2


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def config_default(config_class, name: str):
    """A setting's default, read from the dataclass that holds it, so that the command line
    and the Python API cannot disagree."""
    return next(f.default for f in dataclasses.fields(config_class) if f.name == name)


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a finite positive number, got {value}")
    return value


def non_negative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not value >= 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text}")
    return value
