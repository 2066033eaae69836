"""Helpers shared by the sub-commands: argument types and output."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from modelctl.config import RobotConfig
    from modelctl.model import RobotModel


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
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"'{text}' is not a finite number")
    return value


def add_urdf_argument(parser: argparse.ArgumentParser, default_name: str, flag: str = "--urdf",
                      what: str = "the arm") -> None:
    parser.add_argument(flag, type=Path, default=None, metavar="PATH",
                        help=f"URDF of {what} (default: the shipped urdf/{default_name}); "
                        "its configuration is the .toml of the same name beside it")
    if flag == "--urdf":
        parser.add_argument("--package-dir", dest="package_dir", type=Path, action="append",
                            default=[], metavar="DIR",
                            help="a folder holding the packages of package:// meshes "
                            "(repeatable; searched before ROS_PACKAGE_PATH, AMENT_PREFIX_PATH "
                            "and the folders above the URDF)")


def load_arm(args: argparse.Namespace, default_name: str, required: bool = False,
             flag: str = "urdf") -> tuple[RobotModel, RobotConfig]:
    """The model of ``--urdf`` (or the shipped one) and its configuration ([model] lock)."""
    from modelctl.config import load_config
    from modelctl.model import RobotModel
    from modelctl.resources import shipped_urdf
    from modelctl.urdf import read_urdf

    path = getattr(args, flag)
    urdf = path if path is not None else shipped_urdf(default_name)
    read_urdf(urdf)                  # a missing or broken URDF is named before its .toml
    cfg = load_config(urdf, required=required)
    model = RobotModel.from_urdf(urdf, getattr(args, "package_dir", ()), cfg.model.lock)
    return model, cfg


def print_json(obj: object) -> None:
    json.dump(obj, sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")


def fmt(value: float) -> str:
    return f"{value:.3e}"
