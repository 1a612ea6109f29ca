"""Login under attack: concurrent guessing, floods of unknown names, stale forms.

Issue 13, items 1, 2 and 12. The hasher is instrumented (``GatedHasher``): its
``verify`` waits on a gate, so a test can hold every password check in flight and
count how many run at once, without depending on how fast argon2 is.
"""

from __future__ import annotations

import asyncio
from collections import Counter
from typing import Any

import httpx
import pytest

from tests.api._support import PASSWORD, login

from .conftest import Live, login_form, wait_until


@pytest.mark.timeout(60)
def test_concurrent_guesses_for_one_account_are_limited(make_live: Any) -> None:
    """Item 1: ten simultaneous wrong passwords for ``admin``: at most the free
    failures (5) are checked at all; the others get 429 with Retry-After."""
    live = make_live(login_max_concurrent_checks=16)
    responses = _flood_counting(live, ["admin"] * 10, "wrong password 123")
    statuses = Counter(r.status_code for r in responses)
    assert live.hasher.calls <= 5, statuses
    assert statuses[401] <= 5 and statuses[429] >= 5, statuses
    assert all("retry-after" in r.headers for r in responses if r.status_code == 429)


def _flood_counting(live: Live, names: list[str], password: str) -> list[httpx.Response]:
    """Flood with the gate closed; open it once every request is answered or checking."""
    hasher = live.hasher
    hasher.gate.clear()
    hasher.reset_counts()
    answered: list[int] = []

    async def one(client: httpx.AsyncClient, name: str, csrf: str) -> httpx.Response:
        r = await client.post(
            "/login",
            data={"username": name, "password": password, "csrf_token": csrf},
            follow_redirects=False,
        )
        answered.append(r.status_code)
        return r

    async def main() -> list[httpx.Response]:
        async with httpx.AsyncClient(base_url=live.base, timeout=60.0) as client:
            page = await client.get("/login")
            csrf = page.text.split('name="csrf_token" value="', 1)[1].split('"', 1)[0]
            task = asyncio.gather(*(one(client, n, csrf) for n in names))
            loop = asyncio.get_running_loop()
            settled = await loop.run_in_executor(
                None,
                lambda: wait_until(
                    lambda: hasher.in_flight + len(answered) >= len(names), timeout_s=20.0
                ),
            )
            hasher.gate.set()
            out = await task
            assert settled, f"{hasher.in_flight} checking, {len(answered)} answered"
            return list(out)

    return asyncio.run(main())


@pytest.mark.timeout(60)
def test_unknown_name_flood_is_bounded_and_off_the_route_pool(make_live: Any) -> None:
    """Item 2: ten simultaneous logins with new names: never more than the bound of
    password checks at once, the rest refused at once (503 + Retry-After); the checks
    run on their own threads; the clinician's dashboard data still answers meanwhile."""
    live = make_live(login_max_concurrent_checks=2, login_free_failures_per_address=100)
    hasher = live.hasher
    with live.client() as clinician:
        live.login(clinician)
        names = [f"nobody{i}" for i in range(10)]
        hasher.gate.clear()
        hasher.reset_counts()
        answered: list[httpx.Response] = []

        async def one(client: httpx.AsyncClient, name: str, csrf: str) -> httpx.Response:
            r = await client.post(
                "/login",
                data={"username": name, "password": "guess guess 1", "csrf_token": csrf},
                follow_redirects=False,
            )
            answered.append(r)
            return r

        async def main() -> tuple[list[httpx.Response], int]:
            async with httpx.AsyncClient(base_url=live.base, timeout=60.0) as client:
                page = await client.get("/login")
                csrf = page.text.split('name="csrf_token" value="', 1)[1].split('"', 1)[0]
                task = asyncio.gather(*(one(client, n, csrf) for n in names))
                loop = asyncio.get_running_loop()
                settled = await loop.run_in_executor(
                    None,
                    lambda: wait_until(
                        lambda: hasher.in_flight + len(answered) >= len(names), timeout_s=20.0
                    ),
                )
                # While the checks are held, the clinician's sync route still answers.
                sessions = await loop.run_in_executor(
                    None, lambda: clinician.get("/api/sessions").status_code
                )
                hasher.gate.set()
                out = await task
                assert settled, f"{hasher.in_flight} checking, {len(answered)} answered"
                return list(out), sessions

        responses, sessions_status = asyncio.run(main())
    statuses = Counter(r.status_code for r in responses)
    assert hasher.max_in_flight <= 2, hasher.max_in_flight
    assert statuses[401] <= 2 and statuses[503] >= 8, statuses
    assert all(r.headers.get("retry-after") for r in responses if r.status_code == 503)
    assert sessions_status == 200
    assert hasher.threads and all(t.startswith("argon2") for t in hasher.threads), hasher.threads


def test_many_names_from_one_address_are_limited(make_env: Any) -> None:
    """Item 2: the limit also counts failures per client address, whatever the name."""
    env = make_env(login_free_failures_per_address=3)
    client = env.client
    statuses = []
    for i in range(4):
        csrf = login_form(client)
        r = client.post(
            "/login", data={"username": f"name{i}", "password": "x" * 12, "csrf_token": csrf}
        )
        statuses.append(r.status_code)
    assert statuses == [401, 401, 401, 429]
    env.mono.advance(10.0)  # the address's backoff (1 s) has passed
    assert login(env.client) is not None


def test_login_form_expires_on_the_server(make_env: Any) -> None:
    """Item 12: a login form older than ``login_form_max_age_s`` is refused (403),
    even with its cookie kept; a fresh one works. The clock is injected."""
    env = make_env(login_form_max_age_s=300.0)
    client = env.client
    csrf = login_form(client)
    env.wall.advance(301.0)
    r = client.post("/login", data={"username": "admin", "password": PASSWORD, "csrf_token": csrf})
    assert r.status_code == 403 and "expired" in r.text
    csrf = login_form(client)
    env.wall.advance(299.0)
    r = client.post(
        "/login",
        data={"username": "admin", "password": PASSWORD, "csrf_token": csrf},
        follow_redirects=False,
    )
    assert r.status_code == 303
