"""Participant and observer links: random tokens in ``auth.sqlite``, revocable.

- A **participant** link belongs to one session. It reaches that session's
  confirmation page, task page, websocket and questionnaire forms, nothing else.
  The task starts only after the participant confirmed on the first page.
- An **observer** link is read-only: the observer page, its websocket and the 3D
  view. It may be tied to one session (then it sees only that session's data)
  or to none (it follows whatever session is open).

Tokens are ``secrets.token_urlsafe(32)`` (256 bits). They are stored as given, so
the dashboard can show a link again; ``auth.sqlite`` is mode 0600 inside the
0700 data root, like the research data itself.
"""

from __future__ import annotations

import re
import secrets
from dataclasses import dataclass
from typing import Any, Literal

from server.api._accounts import utc_now
from server.api._authdb import AuthDb

LinkRole = Literal["participant", "observer"]
TOKEN_RE = re.compile(r"[A-Za-z0-9_-]{43}")
MAX_LABEL_CHARS = 80


class LinkError(ValueError):
    """A bad link request (role, session, label) or an unknown link; names the field."""


@dataclass(frozen=True, slots=True)
class Link:
    id: int
    token: str
    role: LinkRole
    session_id: str | None
    label: str
    created_utc: str
    created_by: str
    confirmed_utc: str | None
    revoked_utc: str | None

    @property
    def active(self) -> bool:
        return self.revoked_utc is None

    def public(self) -> dict[str, Any]:
        """JSON form for the dashboard (includes the token: the clinician hands it out)."""
        return {
            "id": self.id,
            "token": self.token,
            "role": self.role,
            "session_id": self.session_id,
            "label": self.label,
            "created_utc": self.created_utc,
            "created_by": self.created_by,
            "confirmed_utc": self.confirmed_utc,
            "revoked_utc": self.revoked_utc,
            "active": self.active,
        }


_COLS = "id, token, role, session_id, label, created_utc, created_by, confirmed_utc, revoked_utc"


def looks_like_token(token: object) -> bool:
    return isinstance(token, str) and TOKEN_RE.fullmatch(token) is not None


class LinkStore:
    """Links in an :class:`AuthDb`."""

    def __init__(self, db: AuthDb) -> None:
        self.db = db

    def create(
        self, role: LinkRole, session_id: str | None, *, label: str = "", created_by: str = ""
    ) -> Link:
        if role not in ("participant", "observer"):
            raise LinkError(f"role: must be participant or observer, got {role!r}")
        if role == "participant" and not session_id:
            raise LinkError("session_id: a participant link needs a session")
        if len(label) > MAX_LABEL_CHARS:
            raise LinkError(f"label: at most {MAX_LABEL_CHARS} characters")
        token = secrets.token_urlsafe(32)
        with self.db.connect() as c:
            cur = c.execute(
                "INSERT INTO links (token, role, session_id, label, created_utc, created_by)"
                " VALUES (?, ?, ?, ?, ?, ?)",
                (token, role, session_id, label, utc_now(), created_by),
            )
            row = c.execute(f"SELECT {_COLS} FROM links WHERE id = ?", (cur.lastrowid,))
            return Link(*row.fetchone())

    def by_token(self, token: object) -> Link | None:
        """The link of ``token`` (revoked ones included), or None."""
        if not looks_like_token(token):
            return None
        with self.db.connect() as c:
            row = c.execute(f"SELECT {_COLS} FROM links WHERE token = ?", (token,)).fetchone()
        return None if row is None else Link(*row)

    def get(self, link_id: int) -> Link | None:
        with self.db.connect() as c:
            row = c.execute(f"SELECT {_COLS} FROM links WHERE id = ?", (link_id,)).fetchone()
        return None if row is None else Link(*row)

    def list(self, session_id: str | None = None, role: LinkRole | None = None) -> list[Link]:
        sql, args = f"SELECT {_COLS} FROM links WHERE 1=1", []
        if session_id is not None:
            sql += " AND (session_id = ? OR session_id IS NULL)"
            args.append(session_id)
        if role is not None:
            sql += " AND role = ?"
            args.append(role)
        with self.db.connect() as c:
            return [Link(*r) for r in c.execute(sql + " ORDER BY id DESC", args).fetchall()]

    def confirm(self, token: str) -> None:
        """Record that the participant confirmed the start (first time only)."""
        with self.db.connect() as c:
            c.execute(
                "UPDATE links SET confirmed_utc = ? WHERE token = ? AND confirmed_utc IS NULL",
                (utc_now(), token),
            )

    def revoke(self, link_id: int) -> Link:
        with self.db.connect() as c:
            c.execute(
                "UPDATE links SET revoked_utc = ? WHERE id = ? AND revoked_utc IS NULL",
                (utc_now(), link_id),
            )
            row = c.execute(f"SELECT {_COLS} FROM links WHERE id = ?", (link_id,)).fetchone()
        if row is None:
            raise LinkError(f"link id: no link {link_id}")
        return Link(*row)
