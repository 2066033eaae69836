"""Helpers shared by the sub-commands: argument types and output."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} must be at least 1")
    return value


def finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"'{text}' is not a finite number")
    return value


def add_urdf_argument(parser: argparse.ArgumentParser, default_name: str, flag: str = "--urdf",
                      what: str = "the arm") -> None:
    parser.add_argument(flag, type=Path, default=None, metavar="PATH",
                        help=f"URDF of {what} (default: the shipped urdf/{default_name}); "
                        "its configuration is the .toml of the same name beside it")


def print_json(obj: object) -> None:
    json.dump(obj, sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")


def fmt(value: float) -> str:
    return f"{value:.3e}"
