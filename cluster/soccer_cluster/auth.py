"""Ray's token authentication (on by default from Ray 2.61): one token, drawn once and the same
on every node and every driver of a cluster, in a file that `RAY_AUTH_TOKEN_PATH` names (or
Ray's default, ~/.ray/auth_token). `soccer-cluster token` makes it; docs/cluster.md, "Token"."""

from __future__ import annotations

import os
import secrets
from pathlib import Path
from typing import Optional


def token_path(explicit: Optional[str] = None) -> Path:
    """Where Ray reads the token: `explicit`, else $RAY_AUTH_TOKEN_PATH, else ~/.ray/auth_token."""
    if explicit:
        return Path(explicit)
    env = os.environ.get("RAY_AUTH_TOKEN_PATH")
    return Path(env) if env else Path.home() / ".ray" / "auth_token"


def ensure_token(path: Path) -> bool:
    """Writes a new token (256 random bits as hex, Ray's own form) to `path` unless one is
    there; True when it drew one. Mode 0600, written whole or not at all; an existing empty
    file is a misconfiguration Ray refuses, so it is refused here too."""
    if path.exists():
        if not path.read_text().strip():
            raise ValueError(f"token file {path} is empty: remove it, or put the cluster's token in it")
        return False
    path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    try:
        os.write(fd, secrets.token_hex(32).encode())
        os.fsync(fd)
    finally:
        os.close(fd)
    try:
        os.link(tmp, path)  # never replaces a token another process drew meanwhile
    except FileExistsError:
        return False
    finally:
        tmp.unlink()
    return True


def secret_manifest(name: str, token: str, namespace: Optional[str] = None) -> str:
    """A Kubernetes Secret holding the token under the key `auth_token` (what
    deploy/kubernetes/raycluster.yaml reads into RAY_AUTH_TOKEN)."""
    meta = f"  name: {name}\n" + (f"  namespace: {namespace}\n" if namespace else "")
    return ("apiVersion: v1\nkind: Secret\nmetadata:\n" + meta +
            "type: Opaque\nstringData:\n" + f"  auth_token: \"{token}\"\n")
