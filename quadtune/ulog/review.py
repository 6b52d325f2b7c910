"""Logs from a PX4 Flight Review server: ``review:ID`` or a ``.../plot_app?log=ID`` or
``.../download?log=ID`` URL, downloaded once into a cache.

The server's base URL is ``--review-url``, else ``QUADTUNE_REVIEW_URL``, else
:data:`DEFAULT_REVIEW_URL`; a full URL names its own server. The cache directory is
``--cache-dir``, else ``QUADTUNE_CACHE_DIR``, else ``$XDG_CACHE_HOME/quadtune/review`` (``~/.cache``
without XDG). A download goes to a temporary file, is checked (complete against
``Content-Length``, starts with the ULog magic) and only then renamed to ``<ID>.ulg``.
"""

from __future__ import annotations

import http.client
import os
import re
import tempfile
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from quadtune.core.errors import ConfigError, CorruptLogError, LogError, NotAULogError

__all__ = [
    "DEFAULT_REVIEW_URL",
    "ReviewLog",
    "is_review_ref",
    "parse_review_ref",
    "cache_dir",
    "fetch_review_log",
]

DEFAULT_REVIEW_URL = "https://review.px4.io"
ULOG_MAGIC = b"ULog\x01\x12\x35"
_ID = re.compile(r"^[A-Za-z0-9_-]+$")
_CHUNK = 1 << 16


@dataclass(frozen=True)
class ReviewLog:
    """A log on a Flight Review server: its id and download URL."""

    log_id: str
    url: str


def is_review_ref(text: str) -> bool:
    """``review:ID`` or an http(s) URL."""
    return text.startswith("review:") or re.match(r"^https?://", text) is not None


def parse_review_ref(text: str, base_url: str | None = None) -> ReviewLog:
    """The log id and download URL of ``review:ID`` or a plot_app/download URL."""
    if text.startswith("review:"):
        log_id = text[len("review:") :]
        base = base_url or os.environ.get("QUADTUNE_REVIEW_URL") or DEFAULT_REVIEW_URL
        if not re.match(r"^https?://", base):
            raise ConfigError(f"--review-url {base}: expected an http:// or https:// URL")
        prefix = base.rstrip("/")
    else:
        u = urllib.parse.urlsplit(text)
        ids = urllib.parse.parse_qs(u.query).get("log", [])
        page = u.path.rstrip("/").rsplit("/", 1)
        if not ids or page[-1] not in ("plot_app", "download"):
            raise ConfigError(
                f"{text}: not a Flight Review log URL (expected .../plot_app?log=ID or"
                " .../download?log=ID)"
            )
        log_id = ids[0]
        prefix = urllib.parse.urlunsplit(
            (u.scheme, u.netloc, page[0] if len(page) > 1 else "", "", "")
        )
    if not _ID.match(log_id):
        raise ConfigError(f"{text}: the log id {log_id!r} is not a Flight Review id")
    return ReviewLog(log_id, f"{prefix}/download?log={urllib.parse.quote(log_id)}")


def cache_dir(override: Path | None = None) -> Path:
    """Where downloaded logs are kept (see the module docstring)."""
    if override is not None:
        return override
    env = os.environ.get("QUADTUNE_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(xdg) / "quadtune" / "review"


def _download(
    ref: ReviewLog,
    target: Path,
    progress: Callable[[int, int | None], None] | None,
    timeout_s: float,
) -> None:
    try:
        resp = urllib.request.urlopen(ref.url, timeout=timeout_s)  # noqa: S310 - http(s) only
    except urllib.error.HTTPError as exc:
        raise LogError(f"{ref.url}: HTTP {exc.code} {exc.reason}") from None
    except (urllib.error.URLError, OSError) as exc:
        reason = getattr(exc, "reason", exc)
        raise LogError(f"{ref.url}: cannot download: {reason}") from None
    with resp:
        size = resp.headers.get("Content-Length")
        total = int(size) if size and size.isdigit() else None
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".part")
        got = 0
        try:
            with os.fdopen(fd, "wb") as f:
                while True:
                    try:
                        chunk = resp.read(_CHUNK)
                    except (OSError, ValueError, http.client.HTTPException) as exc:
                        raise CorruptLogError(
                            f"{ref.url}: download cut after {got} bytes ({exc})"
                        ) from None
                    if not chunk:
                        break
                    if got == 0 and not chunk.startswith(ULOG_MAGIC[: len(chunk)]):
                        raise NotAULogError(f"{ref.url}: the server's answer is not a ULog")
                    f.write(chunk)
                    got += len(chunk)
                    if progress:
                        progress(got, total)
            if total is not None and got < total:
                raise CorruptLogError(f"{ref.url}: download cut after {got} of {total} bytes")
            if got < len(ULOG_MAGIC):
                raise NotAULogError(f"{ref.url}: the server's answer is not a ULog ({got} bytes)")
            os.replace(tmp, target)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise


def fetch_review_log(
    ref: ReviewLog,
    cache: Path,
    progress: Callable[[int, int | None], None] | None = None,
    timeout_s: float = 30.0,
) -> Path:
    """The cached ``<cache>/<id>.ulg``, downloaded first if it is not there."""
    target = cache / f"{ref.log_id}.ulg"
    if target.is_file():
        return target
    try:
        cache.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cache directory {cache}: cannot create it ({exc.strerror})") from None
    _download(ref, target, progress, timeout_s)
    return target
