"""The server's settings: one pydantic-settings class, read from ``GIVEWAY_*`` variables."""

from __future__ import annotations

from functools import lru_cache
from ipaddress import IPv4Network, IPv6Network, ip_network
from pathlib import Path
from urllib.parse import urlsplit

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

# The browser side (plain JS, no build step): `static/` beside the packages in a checkout,
# `server/static` in an installed wheel (setup.py maps the one onto the other).
_INSTALLED_STATIC = Path(__file__).resolve().parent / "static"
_CHECKOUT_STATIC = Path(__file__).resolve().parents[1] / "static"
STATIC_DIR = _INSTALLED_STATIC if _INSTALLED_STATIC.is_dir() else _CHECKOUT_STATIC


class Settings(BaseSettings):
    """Everything the web app and its CLI commands may be configured with.

    Each field is read from the environment variable ``GIVEWAY_<NAME>`` (e.g.
    ``GIVEWAY_DATABASE_URL``); values passed to the constructor win.
    """

    model_config = SettingsConfigDict(env_prefix="GIVEWAY_", extra="ignore")

    data_dir: Path = Field(default=Path("data"), description="SQLite file, logs and artifacts")
    database_url: str | None = Field(
        default=None, description="any SQLAlchemy URL; default: SQLite in data_dir"
    )
    host: str = "127.0.0.1"
    port: int = Field(default=8000, ge=0, le=65535)
    snapshot_hz: float = Field(default=25.0, gt=0, le=120, description="frames per second sent")
    max_bot_speed: float = Field(default=50.0, ge=1, description="fastest bot speed-up allowed")
    max_message_bytes: int = Field(default=4096, ge=64, description="largest WebSocket message")
    ws_messages_per_s: float = Field(
        default=20.0, gt=0, description="run socket's message budget: refill per second"
    )
    ws_message_burst: int = Field(
        default=200, ge=1, description="run socket's message budget: messages at once (4429 past)"
    )
    simulation_threads: int = Field(
        default=1,
        ge=1,
        le=64,
        description="worlds one process steps at once (stepping holds the GIL: a second "
        "thread only takes it from the commits; more cores: more --workers)",
    )
    thread_switch_ms: float = Field(
        default=1.0,
        gt=0,
        le=100,
        description="how long a thread may hold the GIL while another waits (Python's "
        "default 5 ms made the event loop and the commits wait behind the stepping thread)",
    )
    public_url: str | None = Field(
        default=None, description="base URL printed in participant links (default: host:port)"
    )
    allowed_hosts: str = Field(
        default="127.0.0.1,localhost",
        description="Host header values served, comma-separated (* any); public_url's host too",
    )
    trusted_proxies: str = Field(
        default="",
        description="addresses/networks whose X-Forwarded-For is believed, comma-separated",
    )
    open_link_visits_per_minute: float = Field(
        default=30.0, gt=0, description="open-link visits per client address (429 past it)"
    )
    queue_url: str | None = Field(
        default=None,
        description="job queue: redis://…, postgresql://…, sqlite:///…; default: SQLite file",
    )
    queue_name: str = Field(default="giveway", min_length=1, description="huey's queue name")
    embedded_worker: bool = Field(
        default=True, description="giveway serve starts and supervises a job consumer itself"
    )
    artifacts_dir: Path | None = Field(
        default=None, description="trained models (shared by all workers); default data_dir/models"
    )
    job_heartbeat_s: float = Field(default=5.0, gt=0, description="s between a job's heartbeats")
    job_stale_after_s: float = Field(
        default=60.0, gt=0, description="s without a heartbeat before a running job is failed"
    )
    job_progress_interval_s: float = Field(
        default=0.5, ge=0, description="s between progress writes of a running job"
    )

    @field_validator("trusted_proxies")
    @classmethod
    def _proxies_parse(cls, value: str) -> str:
        for entry in filter(None, (p.strip() for p in value.split(","))):
            ip_network(entry, strict=False)  # ValueError: a clear settings error at start
        return value

    @property
    def resolved_database_url(self) -> str:
        """``database_url`` or, when unset, an SQLite file inside ``data_dir``."""
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir / 'giveway.sqlite3').resolve()}"

    @property
    def allowed_host_names(self) -> list[str]:
        """The Host header values served: ``allowed_hosts`` and ``public_url``'s host."""
        names = [name.strip() for name in self.allowed_hosts.split(",") if name.strip()]
        if self.host not in ("0.0.0.0", "::", ""):
            names.append(self.host)  # a specific interface (e.g. a LAN address) is reachable
        if self.public_url:
            public_host = urlsplit(self.public_url).hostname
            if public_host:
                names.append(public_host)
        return list(dict.fromkeys(names))

    @property
    def trusted_proxy_networks(self) -> list[IPv4Network | IPv6Network]:
        """``trusted_proxies`` parsed (a bad entry fails when settings load)."""
        return [
            ip_network(p.strip(), strict=False)
            for p in self.trusted_proxies.split(",")
            if p.strip()
        ]

    @property
    def base_url(self) -> str:
        """Where participants reach the app (used for printed links)."""
        if self.public_url:
            return self.public_url.rstrip("/")
        host = "127.0.0.1" if self.host in ("0.0.0.0", "::", "") else self.host
        return f"http://{host}:{self.port}"


@lru_cache
def get_settings() -> Settings:
    """The process-wide settings (a FastAPI dependency; tests override it)."""
    return Settings()
