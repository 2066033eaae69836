"""What the ``modelctl`` command imports before it runs a command (issue 18, start-up).

Building the parser and printing help must not import the heavy libraries or the parts
of the project a command needs only when it runs; ``fk`` imports the model (Pinocchio, the
URDF reader, the configuration) and nothing of the guard, the loop or the statistics.
Each check runs in a fresh interpreter and compares module sets (no timing: the figures
are in ``python -m bench startup``).
"""

from __future__ import annotations

import json
import subprocess
import sys

#: modules (and their submodules) that building the parser or printing help must not import
NOT_FOR_HELP = ("pinocchio", "coal", "scipy", "numba", "matplotlib", "zenoh", "viser", "can",
                "qpsolvers", "modelctl.safety", "modelctl.loop", "modelctl.experiment",
                "modelctl.monitor", "modelctl.net")
#: ``modelctl.net.link`` is standard library only (Zenoh is imported when a session opens)
#: and owns the endpoint defaults that ``teleop --help`` shows
HELP_MAY_IMPORT = ("modelctl.net", "modelctl.net.link")
#: modules that ``modelctl fk`` must not import
NOT_FOR_FK = ("scipy.stats", "numba", "matplotlib", "zenoh", "viser", "modelctl.safety.guard",
              "modelctl.loop")

_PRELUDE = """
import contextlib, io, json, sys
from modelctl.cli import main

def run(argv):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
    return code, out.getvalue()
"""


def _modules_after(code: str) -> tuple[set[str], dict]:
    """The modules loaded after ``code`` ran in a fresh interpreter, and what it printed
    (``code`` leaves a JSON-able ``result``)."""
    script = (_PRELUDE + code
              + "\nprint(json.dumps({'modules': sorted(sys.modules), 'result': result}))\n")
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=120, check=False)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout.strip().splitlines()[-1])
    return set(out["modules"]), out["result"]


def _offenders(modules: set[str], forbidden: tuple[str, ...],
               allowed: tuple[str, ...] = ()) -> list[str]:
    return sorted(m for m in modules if m not in allowed
                  and any(m == f or m.startswith(f + ".") for f in forbidden))


def test_the_parser_and_every_help_import_nothing_heavy():
    modules, result = _modules_after("""
from modelctl.cli import build_parser
parser = build_parser()
sub = next(a for a in parser._actions if a.dest == "command")
result = {}
for name in ["--help", *sub.choices]:
    argv = ["--help"] if name == "--help" else [name, "--help"]
    code, text = run(argv)
    result[name] = [code, len(text)]
""")
    assert set(result) > {"--help", "fk", "teleop", "stats", "guard", "monitor"}
    for name, (code, length) in result.items():
        assert code == 0 and length > 100, (name, code, length)
    assert _offenders(modules, NOT_FOR_HELP, HELP_MAY_IMPORT) == []


def test_a_usage_error_imports_nothing_heavy():
    modules, result = _modules_after("result = run(['fk', '--q', 'x'])[0]")
    assert result == 2
    assert _offenders(modules, NOT_FOR_HELP, HELP_MAY_IMPORT) == []


def test_fk_imports_the_model_only():
    modules, result = _modules_after("result = run(['fk', '--q', '0', '0', '0', '0', '0'])")
    code, text = result
    assert code == 0 and "tcp          x  0.722300" in text
    assert {"pinocchio", "modelctl.model", "modelctl.config"} <= modules
    assert _offenders(modules, NOT_FOR_FK) == []
