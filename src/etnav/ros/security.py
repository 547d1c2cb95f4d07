"""Security of the live link: Zenoh's TLS, user/password authentication and access
control, so that a robot takes commands only from its supervisor.

:func:`make_security` writes into a folder: a certificate authority (``ca.pem``), the
router's certificate and key for ``127.0.0.1``/``localhost`` (``router.pem``,
``router.key``, made with ``trustme``), the credentials file the router checks
(``users.txt``, ``user:password`` lines) and one password file per user
(``<user>.pw``; mode 0600). Passwords are drawn with :mod:`secrets` (unpredictable on
purpose: this is the one place where etnav's "explicit seed" rule does not apply).

The router's access control (:func:`acl`) denies by default and allows: the supervisor
to publish on every ``cmd_vel`` and to subscribe to every ``odom`` (and the control
keys); robot ``R`` to publish only ``/R/odom`` (and its ready key) and to receive only
``/R/cmd_vel`` (and the start and end keys). A client without a valid certificate
chain or without credentials cannot connect at all.
"""

from __future__ import annotations

import json
import os
import secrets
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import ValidationError

__all__ = ["SUPERVISOR", "Security", "acl", "make_security"]

#: The supervisor's user name.
SUPERVISOR = "supervisor"


@dataclass(frozen=True)
class Security:
    """The files of a secured live link (see :func:`make_security`)."""

    folder: Path

    @property
    def ca(self) -> Path:
        return self.folder / "ca.pem"

    @property
    def cert(self) -> Path:
        return self.folder / "router.pem"

    @property
    def key(self) -> Path:
        return self.folder / "router.key"

    @property
    def users(self) -> Path:
        return self.folder / "users.txt"

    def password_file(self, user: str) -> Path:
        return self.folder / f"{user}.pw"

    def password(self, user: str) -> str:
        p = self.password_file(user)
        if not p.is_file():
            raise ValidationError("user", user, f"a user of {self.users} (no {p})")
        return p.read_text().strip()

    def names(self) -> list[str]:
        """The users of ``users.txt`` (the supervisor and the robots)."""
        return [ln.split(":", 1)[0] for ln in self.users.read_text().splitlines() if ln]

    def tls_server(self) -> dict[str, Any]:
        """``transport/link/tls`` of the router."""
        return {"listen_private_key": str(self.key), "listen_certificate": str(self.cert),
                "root_ca_certificate": str(self.ca)}

    def tls_client(self) -> dict[str, Any]:
        """``transport/link/tls`` of a client: trust only this CA."""
        return {"root_ca_certificate": str(self.ca)}


def make_security(folder: str | os.PathLike[str], robots: Sequence[str]) -> Security:
    """Write a CA, the router's certificate and the credentials of the supervisor and
    of each robot into ``folder`` (created; must not hold an earlier setup)."""
    import trustme

    f = Path(folder)
    f.mkdir(parents=True, exist_ok=True)
    sec = Security(f)
    if sec.users.exists():
        raise ValidationError("folder", str(f), "a folder without a security setup in it")
    ca = trustme.CA()
    leaf = ca.issue_cert("127.0.0.1", "localhost")
    ca.cert_pem.write_to_path(str(sec.ca))
    leaf.cert_chain_pems[0].write_to_path(str(sec.cert))
    leaf.private_key_pem.write_to_path(str(sec.key))
    os.chmod(sec.key, 0o600)
    lines = []
    for user in [SUPERVISOR, *robots]:
        if ":" in user or not user:
            raise ValidationError("robots", user, "names without ':'")
        pw = secrets.token_hex(16)
        p = sec.password_file(user)
        p.write_text(pw + "\n")
        os.chmod(p, 0o600)
        lines.append(f"{user}:{pw}")
    sec.users.write_text("\n".join(lines) + "\n")
    os.chmod(sec.users, 0o600)
    return sec


def acl(robots: Sequence[str], domain_id: int = 0) -> dict[str, Any]:
    """The router's ``access_control`` block (Zenoh 1.x: rules, subjects, policies)."""
    d = str(domain_id)
    rules: list[dict[str, Any]] = [
        {"id": "supervisor", "permission": "allow", "flows": ["ingress", "egress"],
         "messages": ["put", "declare_subscriber"], "key_exprs": [f"{d}/**", "@etnav/**"]},
        {"id": "graph", "permission": "allow", "flows": ["ingress", "egress"],
         "messages": ["liveliness_token"], "key_exprs": [f"@ros2_lv/{d}/**"]}]
    subjects: list[dict[str, Any]] = [{"id": SUPERVISOR, "usernames": [SUPERVISOR]}]
    policies: list[dict[str, Any]] = [{"rules": ["supervisor", "graph"],
                                       "subjects": [SUPERVISOR]}]
    for r in robots:
        up = [f"{d}/{r}/odom/**", f"{d}/{r}/mission_state/**", f"@etnav/*/ready/{r}"]
        down = [f"{d}/{r}/cmd_vel/**", f"{d}/{r}/mission/**", "@etnav/*/start",
                "@etnav/*/end"]
        rules += [
            {"id": f"{r}-up", "permission": "allow", "flows": ["ingress"],
             "messages": ["put"], "key_exprs": up},
            {"id": f"{r}-down", "permission": "allow", "flows": ["egress"],
             "messages": ["put"], "key_exprs": down},
            {"id": f"{r}-subs", "permission": "allow", "flows": ["ingress", "egress"],
             "messages": ["declare_subscriber"], "key_exprs": up + down},
            # its node's liveliness tokens only (the node name is the 9th chunk)
            {"id": f"{r}-graph", "permission": "allow", "flows": ["ingress"],
             "messages": ["liveliness_token"],
             "key_exprs": [f"@ros2_lv/{d}/*/*/*/*/*/*/{r}", f"@ros2_lv/{d}/*/*/*/*/*/*/{r}/**"]},
        ]
        subjects.append({"id": r, "usernames": [r]})
        policies.append({"rules": [f"{r}-up", f"{r}-down", f"{r}-subs", f"{r}-graph"],
                         "subjects": [r]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}


def secure(config: Any, mode: str, sec: Security, user: str | None,
           robots: Sequence[str] = ()) -> None:
    """Add TLS, credentials and (router) access control to a Zenoh ``config``."""
    if mode == "router":
        config.insert_json5("transport/link/tls", json.dumps(sec.tls_server()))
        config.insert_json5("transport/auth/usrpwd", json.dumps({
            "user": "router", "password": secrets.token_hex(8),
            "dictionary_file": str(sec.users)}))
        config.insert_json5("access_control", json.dumps(acl(robots)))
        return
    config.insert_json5("transport/link/tls", json.dumps(sec.tls_client()))
    if user is not None:
        config.insert_json5("transport/auth/usrpwd", json.dumps({
            "user": user, "password": sec.password(user)}))
