"""The Zenoh session of a station: endpoints, TLS with mutual authentication, access control.

Eclipse Zenoh (``eclipse-zenoh``; the middleware ROS 2 also offers as rmw_zenoh) carries
the messages of :mod:`.messages`. Each station opens one peer session: the arm's side
*listens* on an endpoint, the operator's side *connects* to it. Nothing else: multicast and
gossip scouting are off (no discovery traffic, no unexpected peers) and the operator's
station listens nowhere.

Endpoints are ``tcp/HOST:PORT`` or ``tls/HOST:PORT``. Plain ``tcp`` is accepted only on a
loopback address (127.0.0.0/8, ::1, localhost): across machines the link must be ``tls``
with a certificate set (:class:`TlsFiles`, e.g. from ``modelctl certs``): both sides
present a certificate signed by the set's CA (mutual TLS), the connecting side checks the
listener's name against its certificate, and the listener's access control list lets only
the configured operator's certificate common name publish (or do anything else) on the
session's keys; every other peer gets Zenoh's default permission *deny*, which Zenoh logs
("did not match any configured ACL subject"), and a peer without a valid certificate never
completes the handshake (logged as a TLS alert).
"""

from __future__ import annotations

import contextlib
import ipaddress
import json
import os
import re
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from modelctl.errors import InputError

#: the key prefix of the messages (``<prefix>/master``, ``<prefix>/arm/…``)
DEFAULT_PREFIX = "modelctl"
#: the default endpoint: loopback only
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
#: Zenoh's log filter of a station: warnings, plus the access control's refusals
LOG_FILTER = "warn,zenoh::net::routing::interceptor::access_control=info"
#: the target of Zenoh's connection attempts; it tells the connecting side why an attempt
#: failed only at level debug (:class:`ZenohLog` reads it there)
_ATTEMPTS = "zenoh::net::runtime::orchestrator"
#: how long the operator's station waits for an arm's station that accepts it and sends its
#: state, or that stays connected but quiet (docs/network.md): the arm's side waits as long
#: for the operator (``connect_timeout``), so either station may be started first; the
#: arm's station took up to 19 s from its start to listening and 0.02-6.8 s more to its
#: first state on 2 busy cores
OPERATOR_CONNECT_TIMEOUT = 60.0
#: how long the operator's station goes on without the arm's state once it is refused (TLS,
#: the access list) or, after the first state, once the arm's side is gone: three halt
#: timeouts of the arm's side (1 s), which by then has halted
OPERATOR_STATE_TIMEOUT = 3.0
#: the Zenoh messages the operator may exchange with the arm's side
_ACL_MESSAGES = ["put", "delete", "declare_subscriber", "query", "reply",
                 "declare_queryable", "liveliness_token", "declare_liveliness_subscriber",
                 "liveliness_query"]


@dataclass(frozen=True)
class Endpoint:
    protocol: str
    host: str
    port: int

    @property
    def text(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{self.protocol}/{host}:{self.port}"

    @property
    def loopback(self) -> bool:
        if self.host == "localhost":
            return True
        try:
            return ipaddress.ip_address(self.host).is_loopback
        except ValueError:
            return False


def parse_endpoint(text: str, option: str = "--listen") -> Endpoint:
    """``tcp/HOST:PORT`` or ``tls/HOST:PORT``; a one-line :class:`InputError` otherwise."""
    proto, sep, rest = text.strip().partition("/")
    host, colon, port = rest.rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    if not sep or proto not in ("tcp", "tls") or not colon or not host:
        raise InputError(f"{option} {text!r} is not an endpoint; write tcp/HOST:PORT (this "
                         "machine only: tcp/127.0.0.1:7447) or tls/HOST:PORT (across machines)")
    try:
        p = int(port)
    except ValueError:
        p = -1
    if not 0 < p < 65536:
        raise InputError(f"{option} {text!r}: port {port!r} is not a number in 1..65535")
    return Endpoint(proto, host, p)


@dataclass(frozen=True)
class TlsFiles:
    """A certificate set: the CA's certificate and this station's certificate and key."""

    ca: Path
    cert: Path
    key: Path

    @classmethod
    def in_dir(cls, folder: Path, identity: str) -> TlsFiles:
        """``ca.pem``, ``IDENTITY.pem`` and ``IDENTITY.key`` in ``folder`` (the layout of
        ``modelctl certs``)."""
        files = cls(folder / "ca.pem", folder / f"{identity}.pem", folder / f"{identity}.key")
        for f in (files.ca, files.cert, files.key):
            if not f.is_file():
                raise InputError(f"--tls {folder}: {f.name} is missing; create the set with "
                                 f"'modelctl certs {folder}' (see docs/network.md)")
        return files

    def common_name(self) -> str | None:
        """The common name of this station's certificate (what the arm's access control
        list judges), read with ``openssl``; None if that cannot be done."""
        import shutil
        import subprocess

        exe = shutil.which("openssl")
        if exe is None:
            return None
        try:
            r = subprocess.run([exe, "x509", "-in", str(self.cert), "-noout", "-subject",
                                "-nameopt", "RFC2253"], capture_output=True, text=True,
                               timeout=5.0, check=False)
        except (OSError, subprocess.SubprocessError):
            return None
        m = re.search(r"(?:^|[=,])CN=((?:[^,\\]|\\.)+)", r.stdout.strip())
        return m.group(1) if r.returncode == 0 and m else None


@dataclass(frozen=True)
class LinkOptions:
    """How a station opens its session. ``listen`` (the arm) or ``connect`` (the operator);
    ``tls``: the certificate set (required for ``tls/`` endpoints); ``operator_cn``: the
    common name whose certificate may publish readings (the arm's ACL)."""

    endpoint: Endpoint
    listen: bool
    tls: TlsFiles | None = None
    operator_cn: str = "operator"
    prefix: str = DEFAULT_PREFIX

    def __post_init__(self) -> None:
        opt = "--listen" if self.listen else "--connect"
        if self.endpoint.protocol == "tcp" and not self.endpoint.loopback:
            raise InputError(f"{opt} {self.endpoint.text}: plain tcp is for this machine only "
                             "(a loopback address); across machines use tls/HOST:PORT with "
                             "--tls DIR (modelctl certs)")
        if self.endpoint.protocol == "tls" and self.tls is None:
            raise InputError(f"{opt} {self.endpoint.text} needs a certificate set: give "
                             "--tls DIR (create one with 'modelctl certs DIR')")
        if self.endpoint.protocol == "tcp" and self.tls is not None:
            raise InputError(f"{opt} {self.endpoint.text}: --tls needs a tls/HOST:PORT "
                             "endpoint")
        if not self.prefix or any(c in self.prefix for c in "*$#?") or \
                self.prefix.strip("/") != self.prefix:
            raise InputError(f"--key {self.prefix!r} is not a plain key prefix; write e.g. "
                             "modelctl or lab/arm1")

    def key(self, name: str) -> str:
        return f"{self.prefix}/{name}"


def zenoh_config(opts: LinkOptions) -> dict[str, Any]:
    """The session's configuration (Zenoh's JSON5 keys) as a dict."""
    ep = opts.endpoint.text
    cfg: dict[str, Any] = {
        "mode": "peer",
        "listen": {"endpoints": [ep] if opts.listen else []},
        "connect": {"endpoints": [] if opts.listen else [ep]},
        "scouting": {"multicast": {"enabled": False}},
    }
    if opts.tls is not None:
        t = opts.tls
        cfg["transport"] = {"link": {"tls": {
            "root_ca_certificate": str(t.ca),
            "listen_certificate": str(t.cert), "listen_private_key": str(t.key),
            "connect_certificate": str(t.cert), "connect_private_key": str(t.key),
            "enable_mtls": True, "verify_name_on_connect": True}}}
        if opts.listen:
            cfg["access_control"] = {
                "enabled": True, "default_permission": "deny",
                "rules": [{"id": "operator", "permission": "allow",
                           "flows": ["ingress", "egress"], "messages": _ACL_MESSAGES,
                           "key_exprs": [f"{opts.prefix}/**"]}],
                "subjects": [{"id": "operator", "cert_common_names": [opts.operator_cn]}],
                "policies": [{"rules": ["operator"], "subjects": ["operator"]}],
            }
    return cfg


_logging = False
_redirected = False
_log_filter = LOG_FILTER
_zenoh_log: ZenohLog | None = None
_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_SOURCE = re.compile(r"\s+at \S+\.rs:\d+\.*")


class ZenohLog:
    """Zenoh's log of this process read through a pipe on descriptor 1 (where Rust's
    ``tracing`` writes): every line is copied to stderr except the connection attempts
    that :func:`capture_zenoh_log` enables (debug) only to learn why an attempt failed.
    Zenoh tells the connecting side that nowhere else: its session opens either way and
    retries in the background (a TLS refusal: "invalid peer certificate: UnknownIssuer",
    "received fatal alert: UnknownCA"; nothing listening: "Connection refused")."""

    def __init__(self, read_fd: int, hide_attempts: bool) -> None:
        self._fd = read_fd
        self._hide = hide_attempts
        self._failure: tuple[float, str, str] | None = None
        self._connected = -1.0
        self._thread = threading.Thread(target=self._pump, name="zenoh-log", daemon=True)
        self._thread.start()

    def failure(self) -> tuple[str, str] | None:
        """(endpoint, reason) of the newest failed connection attempt, unless an attempt
        succeeded after it."""
        f = self._failure
        if f is None or f[0] < self._connected:
            return None
        return f[1], f[2]

    def _pump(self) -> None:
        rest = b""
        while True:
            try:
                chunk = os.read(self._fd, 65536)
            except OSError:
                chunk = b""
            if not chunk:
                break
            *lines, rest = (rest + chunk).split(b"\n")
            for line in lines:
                self._line(line + b"\n")
        if rest:
            self._line(rest + b"\n")
        os.close(self._fd)

    def _line(self, raw: bytes) -> None:
        text = _ANSI.sub("", raw.decode("utf-8", "replace")).strip()
        words = text.split(maxsplit=2)
        attempt = _ATTEMPTS + ":" in text
        if attempt:
            self._note(text)
        if attempt and self._hide and len(words) > 1 and words[1] in ("DEBUG", "TRACE"):
            return
        with contextlib.suppress(OSError):
            os.write(2, raw)

    def _note(self, text: str) -> None:
        m = re.search(r"Unable to connect to configured peer (\S+?)! (.*)$", text)
        if m is not None:
            reason = _SOURCE.sub("", m.group(2))
            reason = re.sub(r"\.*\s*Retry in [^ ]+$", "", reason).replace("[", "")
            reason = re.sub(r"^Can not create a new \w+ link bound to .*?: (?=\S)", "",
                            reason.replace("]", "")).strip(" .")
            self._failure = (time.monotonic(), m.group(1), reason[:200])
        elif "Successfully connected to configured peer" in text:
            self._connected = time.monotonic()

    def stop(self, timeout: float = 1.0) -> None:
        """Point descriptor 1 at stderr (Zenoh writes there from now on), copy what is
        still in the pipe."""
        sys.stdout.flush()
        os.dup2(2, 1)                     # closes the pipe's last write end: EOF
        self._thread.join(timeout)


def capture_zenoh_log() -> ZenohLog:
    """Like :func:`native_output_to_stderr` (Python's ``sys.stdout`` keeps the standard
    output, Zenoh's log goes to stderr), through a :class:`ZenohLog` that keeps why
    connection attempts failed. Call it once, before the first session opens."""
    global _redirected, _zenoh_log, _log_filter
    if _zenoh_log is not None:
        return _zenoh_log
    sys.stdout.flush()
    saved = os.dup(1)
    r, w = os.pipe()
    os.dup2(w, 1)
    os.close(w)
    sys.stdout = os.fdopen(saved, "w", buffering=1, encoding="utf-8")
    _redirected = True
    own = "RUST_LOG" not in os.environ           # else the user's filter decides
    if own:
        _log_filter = f"{LOG_FILTER},{_ATTEMPTS}=debug"
    _zenoh_log = ZenohLog(r, hide_attempts=own)
    return _zenoh_log


def zenoh_log() -> ZenohLog | None:
    """The capture of :func:`capture_zenoh_log`, if this process made one."""
    return _zenoh_log


def native_output_to_stderr() -> None:
    """Zenoh's log (Rust ``tracing``) is written to file descriptor 1. A command whose
    standard output is its result (a summary table, JSON) calls this once before it opens a
    session: descriptor 1 then goes to stderr, and Python's ``sys.stdout`` keeps the
    original standard output."""
    global _redirected
    if _redirected:
        return
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    sys.stdout = os.fdopen(saved, "w", buffering=1, encoding="utf-8")
    _redirected = True


def open_session(opts: LinkOptions) -> Any:
    """A Zenoh session for ``opts``; a one-line :class:`InputError` if it cannot open (the
    port is taken, a certificate file is unreadable …)."""
    import zenoh

    global _logging
    if not _logging:
        zenoh.init_log_from_env_or(_log_filter)
        _logging = True
    conf = zenoh.Config()
    for k, v in zenoh_config(opts).items():
        conf.insert_json5(k, json.dumps(v))
    try:
        return zenoh.open(conf)
    except zenoh.ZError as exc:
        what = "listen on" if opts.listen else "connect to"
        raise InputError(f"cannot {what} {opts.endpoint.text}: "
                         f"{str(exc).splitlines()[0] if str(exc) else exc}") from None
