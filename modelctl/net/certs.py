"""A test certificate set for the link's mutual TLS, made with ``openssl``.

:func:`create_cert_set` writes into a folder: ``ca.pem``/``ca.key`` (a self-signed CA),
and for each identity ``NAME.pem``/``NAME.key`` (an EC P-256 key and a certificate signed
by the CA with common name NAME, usable as TLS server and client). The arm's certificate
names the hosts the operator connects to (``subjectAltName``: IP addresses and DNS names),
since the connecting side checks the name. The same recipe by hand is in docs/network.md.
Keys are written readable by their owner only. For a test bench: a real deployment keeps
the CA's key off both stations.
"""

from __future__ import annotations

import ipaddress
import os
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

from modelctl.errors import InputError

_CA_EXT = "basicConstraints=critical,CA:TRUE\nkeyUsage=critical,keyCertSign,cRLSign\n"
_LEAF_EXT = ("basicConstraints=critical,CA:FALSE\n"
             "keyUsage=critical,digitalSignature,keyEncipherment\n"
             "extendedKeyUsage=serverAuth,clientAuth\n")


def _san(hosts: Sequence[str]) -> str:
    items = []
    for h in hosts:
        try:
            ipaddress.ip_address(h)
            items.append(f"IP:{h}")
        except ValueError:
            if not h or any(c in h for c in ", /\\"):
                raise InputError(f"--arm-host {h!r} is neither an IP address nor a host "
                                 "name") from None
            items.append(f"DNS:{h}")
    return "subjectAltName=" + ",".join(items) + "\n"


def _openssl(*args: str) -> None:
    exe = shutil.which("openssl")
    if exe is None:
        raise InputError("openssl is not installed; install it (apt install openssl) or make "
                         "the certificates as docs/network.md shows")
    r = subprocess.run([exe, *args], capture_output=True, text=True, check=False)
    if r.returncode != 0:
        last = (r.stderr.strip().splitlines() or ["?"])[-1]
        raise InputError(f"openssl {args[0]} failed: {last}")


def create_cert_set(folder: Path, arm_hosts: Sequence[str] = ("127.0.0.1", "localhost"),
                    identities: Sequence[str] = ("arm", "operator"), days: int = 365,
                    ca_name: str = "modelctl test CA", overwrite: bool = False) -> list[Path]:
    """Write the CA and one certificate per identity (the first is the arm's, with the
    ``arm_hosts`` as its names). Returns the files written."""
    folder = Path(folder)
    names = list(dict.fromkeys(identities))
    for n in names:
        if not n or not all(c.isalnum() or c in "-_." for c in n):
            raise InputError(f"identity {n!r}: use letters, digits, '-', '_', '.'")
    targets = [folder / "ca.pem", folder / "ca.key"] + [
        folder / f"{n}.{ext}" for n in names for ext in ("pem", "key")]
    existing = [t.name for t in targets if t.exists()]
    if existing and not overwrite:
        raise InputError(f"{folder}: {', '.join(existing)} exist already; choose an empty "
                         "folder or give --force")
    folder.mkdir(parents=True, exist_ok=True)
    old_umask = os.umask(0o077)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            t = Path(tmp)
            (t / "ca.ext").write_text(_CA_EXT)
            ca_key, ca_pem = folder / "ca.key", folder / "ca.pem"
            _openssl("req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1",
                     "-nodes", "-keyout", str(ca_key), "-out", str(ca_pem), "-days", str(days),
                     "-subj", f"/CN={ca_name}", "-extensions", "v3_ca_modelctl",
                     "-config", str(_req_config(t)))
            for k, n in enumerate(names):
                ext = t / f"{n}.ext"
                ext.write_text(_LEAF_EXT + (_san(arm_hosts) if k == 0 else ""))
                key, csr, pem = folder / f"{n}.key", t / f"{n}.csr", folder / f"{n}.pem"
                _openssl("req", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1",
                         "-nodes", "-keyout", str(key), "-out", str(csr), "-subj", f"/CN={n}",
                         "-config", str(_req_config(t)))
                _openssl("x509", "-req", "-in", str(csr), "-CA", str(ca_pem), "-CAkey",
                         str(ca_key), "-CAcreateserial", "-CAserial", str(t / "ca.srl"),
                         "-out", str(pem), "-days", str(days), "-extfile", str(ext))
    finally:
        os.umask(old_umask)
    for p in targets:
        if p.suffix == ".pem":
            p.chmod(0o644)
    return targets


def _req_config(tmp: Path) -> Path:
    """A minimal openssl request configuration (independent of the system's)."""
    p = tmp / "req.cnf"
    if not p.exists():
        p.write_text("[req]\ndistinguished_name=dn\nprompt=no\n[dn]\n"
                     "[v3_ca_modelctl]\n" + _CA_EXT)
    return p
