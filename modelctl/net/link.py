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

import ipaddress
import json
import os
import sys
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
        zenoh.init_log_from_env_or(LOG_FILTER)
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
