"""The view's web server: a viser server on loopback by default, read-only.

Anyone who can reach the address can watch; nothing on the page sends anything to the
loop (the page only draws what the view process is given). Binding to another address
than loopback is the user's explicit choice (``--host``) and prints a warning.
"""

from __future__ import annotations

import contextlib
import io
import ipaddress
import logging
import socket
import sys
from typing import IO, Any

from modelctl.errors import InputError

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8080


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and ``localhost``."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_address(host: str, port: int, stream: IO[str] | None = sys.stderr) -> None:
    """Refuse a port outside 1-65535 or one already taken; warn about a non-loopback host."""
    if not 0 < port < 65536:
        raise InputError(f"--port {port} is not a TCP port; give 1-65535")
    if not is_loopback(host) and stream is not None:
        stream.write(f"warning: the view listens on {host}:{port}: anyone on that network can "
                     "watch the session (read-only); leave out --host to keep it on "
                     f"{DEFAULT_HOST}\n")
        stream.flush()
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError as exc:
            raise InputError(f"cannot listen on {host}:{port} ({exc.strerror}); give another "
                             "--port (or a --host of this machine)") from None


def start_server(host: str, port: int) -> Any:
    """A viser server on ``host:port``: no share button, no share tunnel, no banner."""
    import viser
    from viser import _messages

    # a browser's speculative connection that sends nothing is logged as a traceback
    logging.getLogger("websockets.server").setLevel(logging.CRITICAL)

    # viser prints a banner on stdout even when not verbose; stdout may carry --json
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host=host, port=port, verbose=False)
    server.gui.configure_theme(show_share_button=False, control_width="large",
                               show_logo=False)
    # the share feature opens a tunnel to an outside service on a client's request; the
    # view is local by design, so its handlers are removed (private API: best effort)
    ws = getattr(server, "_websock_server", None)
    if ws is not None:
        for cls in (_messages.ShareUrlRequest, _messages.ShareUrlDisconnect):
            with contextlib.suppress(Exception):
                ws.unregister_handler(cls)
    server.scene.set_up_direction("+z")
    # a softer environment light than the default keeps the colours readable
    server.scene.configure_environment_map(hdri="studio", environment_intensity=0.45)
    server.scene.configure_default_lights(enabled=True, cast_shadow=False)
    return server


def stop_server(server: Any) -> None:
    """Stop ``server`` without its goodbye line on stdout."""
    with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(Exception):
        server.stop()
