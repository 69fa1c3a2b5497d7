"""The bearer token: where it comes from (`--token`, `--token-file`, `$GATEPLAN_TOKEN`), what a
usable one is, and the FastAPI security dependency that checks it (so `/openapi.json` declares
it and every `/api` operation shows it).
"""

from __future__ import annotations

import hmac
import os
from pathlib import Path
from typing import Annotated

from fastapi import Request, Security
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from planners.errors import InputError

TOKEN_ENV = "GATEPLAN_TOKEN"
MIN_TOKEN = 16  # characters
MAX_TOKEN = 4096

bearer = HTTPBearer(
    auto_error=False,
    scheme_name="bearer",
    description="`Authorization: Bearer TOKEN` with the token `gateplan serve` was given",
)


def check_token(token: str, source: str) -> str:
    """A usable token, or a one-line InputError naming where it came from."""
    if any(c.isspace() for c in token):
        raise InputError(f"{source}: the token holds whitespace; give it without spaces")
    if len(token) < MIN_TOKEN:
        raise InputError(
            f"{source}: the token is {len(token)} characters, at least {MIN_TOKEN} are needed "
            "(e.g. python -c 'import secrets; print(secrets.token_urlsafe(24))')"
        )
    if len(token) > MAX_TOKEN:
        raise InputError(f"{source}: the token is over {MAX_TOKEN} characters")
    return token


def resolve_token(flag: str | None, token_file: str | None) -> str | None:
    """The token from exactly one of --token, --token-file and $GATEPLAN_TOKEN (or None)."""
    env = os.environ.get(TOKEN_ENV)
    given = [
        name
        for name, v in (("--token", flag), ("--token-file", token_file), (f"${TOKEN_ENV}", env))
        if v is not None
    ]
    if len(given) > 1:
        raise InputError(f"{' and '.join(given)}: give the token one way only")
    if flag is not None:
        return check_token(flag, "--token")
    if token_file is not None:
        try:
            text = Path(token_file).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            why = getattr(e, "strerror", None) or "not UTF-8 text"
            raise InputError(f"--token-file {token_file}: cannot read it ({why})") from None
        return check_token(text.strip("\r\n"), f"--token-file {token_file}")
    if env is not None:
        return check_token(env, f"${TOKEN_ENV}")
    return None


async def require_token(
    request: Request,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Security(bearer)],
) -> None:
    """401 unless the request carries the server's token (compared in constant time)."""
    from experiments.service.errors import ApiError

    token = request.app.state.service.options.token
    if token is None:
        return
    given = credentials.credentials.strip() if credentials is not None else ""
    if not (given and hmac.compare_digest(given.encode(), token.encode())):
        raise ApiError(
            401,
            "missing or wrong bearer token",
            "Authorization",
            headers={"WWW-Authenticate": "Bearer"},
        )
