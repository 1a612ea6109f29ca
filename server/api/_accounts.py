"""Clinician accounts: names and argon2id password hashes in ``auth.sqlite``.

Passwords are hashed with argon2-cffi (argon2id); hashes made with older cost
settings are upgraded on the next successful login. Verifying an unknown name
still runs one hash, so the response time does not tell which names exist.
"""

from __future__ import annotations

import contextlib
import re
import secrets
from dataclasses import dataclass
from datetime import UTC, datetime

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError, VerifyMismatchError

from server.api._authdb import AuthDb

USER_NAME_RE = re.compile(r"[a-z][a-z0-9_.-]{0,31}")
MIN_PASSWORD_CHARS = 10
MAX_PASSWORD_CHARS = 1024


class AccountError(ValueError):
    """A bad user name or password, or an unknown/duplicate account; names the field."""


def utc_now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def validate_user_name(name: object) -> str:
    """Return ``name`` if it is 1-32 of ``[a-z0-9_.-]`` starting with a letter."""
    if not isinstance(name, str) or USER_NAME_RE.fullmatch(name) is None:
        raise AccountError(
            "user name: 1-32 characters of a-z 0-9 _ . -, starting with a lower-case letter"
        )
    return name


def validate_password(password: object) -> str:
    if not isinstance(password, str):
        raise AccountError("password: must be text")
    if len(password) < MIN_PASSWORD_CHARS:
        raise AccountError(f"password: at least {MIN_PASSWORD_CHARS} characters")
    if len(password) > MAX_PASSWORD_CHARS:
        raise AccountError(f"password: at most {MAX_PASSWORD_CHARS} characters")
    return password


def generate_password() -> str:
    """A random password for a first-run account (about 96 bits)."""
    return secrets.token_urlsafe(12)


@dataclass(frozen=True, slots=True)
class Account:
    name: str
    created_utc: str
    updated_utc: str


class AccountStore:
    """Clinician accounts in an :class:`AuthDb`."""

    def __init__(self, db: AuthDb, hasher: PasswordHasher | None = None) -> None:
        self.db = db
        self.hasher = hasher or PasswordHasher()
        self._dummy_hash = self.hasher.hash(secrets.token_urlsafe(16))

    def count(self) -> int:
        with self.db.connect() as c:
            return int(c.execute("SELECT COUNT(*) FROM users").fetchone()[0])

    def list(self) -> list[Account]:
        with self.db.connect() as c:
            rows = c.execute("SELECT name, created_utc, updated_utc FROM users ORDER BY name")
            return [Account(*r) for r in rows.fetchall()]

    def exists(self, name: str) -> bool:
        with self.db.connect() as c:
            return c.execute("SELECT 1 FROM users WHERE name = ?", (name,)).fetchone() is not None

    def add(self, name: str, password: str, *, must_change: bool = False) -> Account:
        """Create an account; AccountError if the name is taken or a field is bad.
        ``must_change``: a one-time password (every clinician page but the password
        change refuses until it is changed)."""
        validate_user_name(name)
        digest = self.hasher.hash(validate_password(password))
        now = utc_now()
        with self.db.connect() as c:
            if c.execute("SELECT 1 FROM users WHERE name = ?", (name,)).fetchone():
                raise AccountError(f"user name: {name!r} already exists")
            c.execute(
                "INSERT INTO users (name, password_hash, created_utc, updated_utc,"
                " must_change_password) VALUES (?, ?, ?, ?, ?)",
                (name, digest, now, now, int(must_change)),
            )
        return Account(name, now, now)

    def must_change(self, name: str) -> bool:
        """True while the account's password is a one-time password."""
        with self.db.connect() as c:
            row = c.execute(
                "SELECT must_change_password FROM users WHERE name = ?", (name,)
            ).fetchone()
        return bool(row and row[0])

    def set_password(self, name: str, password: str) -> None:
        """Change a password (it is no longer one-time) and end every web session of
        that account."""
        digest = self.hasher.hash(validate_password(password))
        with self.db.connect() as c:
            cur = c.execute(
                "UPDATE users SET password_hash = ?, updated_utc = ?, must_change_password = 0"
                " WHERE name = ?",
                (digest, utc_now(), name),
            )
            if cur.rowcount == 0:
                raise AccountError(f"user name: no account {name!r}")
            c.execute("DELETE FROM web_sessions WHERE user_name = ?", (name,))

    def remove(self, name: str) -> None:
        with self.db.connect() as c:
            if c.execute("DELETE FROM users WHERE name = ?", (name,)).rowcount == 0:
                raise AccountError(f"user name: no account {name!r}")

    def verify(self, name: str, password: str) -> bool:
        """True if ``password`` is the account's; rehashes with current costs if needed."""
        with self.db.connect() as c:
            row = c.execute("SELECT password_hash FROM users WHERE name = ?", (name,)).fetchone()
        if row is None or not isinstance(password, str) or len(password) > MAX_PASSWORD_CHARS:
            self._burn(password)
            return False
        try:
            self.hasher.verify(row[0], password)
        except (VerifyMismatchError, VerificationError, InvalidHashError):
            return False
        if self.hasher.check_needs_rehash(row[0]):
            with self.db.connect() as c:
                c.execute(
                    "UPDATE users SET password_hash = ? WHERE name = ?",
                    (self.hasher.hash(password), name),
                )
        return True

    def _burn(self, password: object) -> None:
        """Spend one verification so unknown names cost as much time as known ones."""
        with contextlib.suppress(VerifyMismatchError, VerificationError, InvalidHashError):
            self.hasher.verify(self._dummy_hash, str(password)[:MAX_PASSWORD_CHARS])
