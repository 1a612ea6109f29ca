"""The web layer: app factory, settings, websockets hub, access control.

Public API::

    Settings, SettingsError, load_secret_key   # server.api._settings
    create_app                                 # server.api._app
    Hub                                        # server.api._hub (the runtime's Publisher)
    AccountStore, AccountError, AuthDb         # clinician accounts (auth.sqlite)
    LinkStore, Link                            # participant / observer links

See docs/api.md for routes, roles, the websocket protocol and the security choices.
"""

from server.api._accounts import (
    Account,
    AccountError,
    AccountStore,
    generate_password,
    validate_user_name,
)
from server.api._app import create_app
from server.api._authdb import AuthDb
from server.api._channel import Channel, Outbound
from server.api._hub import Hub
from server.api._links import Link, LinkError, LinkStore
from server.api._settings import Settings, SettingsError, is_loopback_host, load_secret_key
from server.api._wiring import cpu_plan, pin_this_process

__all__ = [
    "Account",
    "AccountError",
    "AccountStore",
    "AuthDb",
    "Channel",
    "Hub",
    "Link",
    "LinkError",
    "LinkStore",
    "Outbound",
    "Settings",
    "SettingsError",
    "cpu_plan",
    "create_app",
    "generate_password",
    "is_loopback_host",
    "load_secret_key",
    "pin_this_process",
    "validate_user_name",
]
