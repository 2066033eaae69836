"""``modelctl study``: record what a real study needs beyond the teleop run.

``modelctl study score FILE ID STRATEGY SCORE`` writes the ease-of-use score (1 = too hard
… 5 = very easy, thesis §9.1) that participant ID gave STRATEGY into the study FILE. The
score is what the participant said: it is validated (a whole number 1..5), never rounded
or invented, and an existing score is changed only with --replace. The file is rewritten
atomically (temporary file, fsync, rename). Format: docs/experiment.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("study", help="record scores in a study file", description=__doc__)
    actions = p.add_subparsers(dest="action", metavar="ACTION", parser_class=type(p))
    actions.required = True
    s = actions.add_parser("score", help="record the score a participant gave a strategy",
                           description=__doc__)
    s.add_argument("file", type=Path, metavar="FILE", help="the study file (CSV)")
    s.add_argument("participant", metavar="ID", help="the participant's id in the file")
    s.add_argument("strategy", metavar="STRATEGY", help="the strategy that was scored")
    s.add_argument("score", metavar="SCORE", help="the participant's score, 1..5")
    s.add_argument("--replace", action="store_true", help="change an existing score")
    s.set_defaults(run=run_score)


def run_score(args: argparse.Namespace) -> int:
    from modelctl.experiment.study import parse_score, set_score

    score = parse_score(args.score)
    old = set_score(args.file, args.participant, args.strategy, score,
                    replace_score=args.replace)
    change = "" if old is None else f" (was {old})"
    print(f"{args.file}: participant {args.participant} scored {args.strategy} {score}{change}")
    return 0
