"""analyze over many logs, --compare, Flight Review input and output paths checked before work."""

from __future__ import annotations

import http.server
import json
import shutil
import threading
from collections.abc import Iterator
from pathlib import Path

import pandas as pd
import pytest
from helpers.flights import write_px4_circle_flight
from helpers.samples import V115, V116
from typer.testing import CliRunner

from quadtune.cli import app

REPO = Path(__file__).resolve().parents[2]
CIRCLE = REPO / "configs" / "thesis_circle.yaml"
runner = CliRunner()


@pytest.fixture(scope="module")
def flights(tmp_path_factory) -> Path:
    """A directory with two circle flights (one reversed) and, in a subdirectory, a bad log."""
    d = tmp_path_factory.mktemp("fleet")
    write_px4_circle_flight(d / "a.ulg")
    write_px4_circle_flight(d / "b.ulg", reverse=True, seed=1)
    (d / "sub").mkdir()
    (d / "sub" / "broken.ulg").write_text("this is not a ULog\n")
    return d


def test_a_directory_gives_one_table_with_a_row_per_log_and_segment(flights, tmp_path) -> None:
    csv, parquet = tmp_path / "t.csv", tmp_path / "out" / "t.parquet"
    args = ["analyze", str(flights), "--config", str(CIRCLE), "--csv", str(csv)]
    res = runner.invoke(app, [*args, "--parquet", str(parquet), "--jobs", "2", "--json"])
    assert res.exit_code == 12, res.output  # the broken log fails, the others are analysed
    doc = json.loads(res.stdout)
    assert doc["n_logs"] == 3 and doc["n_failed"] == 1
    table = pd.read_csv(csv)
    pq = pd.read_parquet(parquet)
    assert list(pq.columns) == list(table.columns)
    assert len(pq) == len(table) == 1 + 2 * (1 + 3)  # bad log row; per log: headline + 3 modes
    logs = table[~table["is_segment"]].set_index(
        table[~table["is_segment"]]["file"].map(lambda p: Path(p).name)
    )
    assert logs.loc["broken.ulg", "error"].startswith(str(flights / "sub" / "broken.ulg"))
    assert logs.loc["a.ulg", "segment"] == "steady" and logs.loc["a.ulg", "laps"] == 3
    assert pd.isna(logs.loc["a.ulg", "error"])
    segs = table[table["is_segment"] & (table["file"] == str(flights / "a.ulg"))]
    assert list(segs["segment"]) == ["AUTO_TAKEOFF", "OFFBOARD", "AUTO_LAND"]
    # the same numbers as the one-log analysis
    one = json.loads(
        runner.invoke(app, ["analyze", str(flights / "a.ulg"), "-c", str(CIRCLE), "--json"]).stdout
    )
    assert logs.loc["a.ulg", "rms_xy_m"] == pytest.approx(one["steady"]["rms_xy_m"], rel=1e-12)
    assert "error:" in res.stderr and "broken.ulg" in res.stderr


def test_many_logs_text_table(flights) -> None:
    res = runner.invoke(app, ["analyze", str(flights / "a.ulg"), str(flights / "b.ulg")])
    assert res.exit_code == 0, res.output
    assert "2 logs, 0 failed" in res.stdout and "a.ulg (tracked)" in res.stdout


def test_compare_prints_metric_deltas(flights, tmp_path) -> None:
    a, b = flights / "a.ulg", flights / "b.ulg"
    res = runner.invoke(app, ["analyze", str(a), "--compare", str(b), "-c", str(CIRCLE), "--json"])
    assert res.exit_code == 0, res.output
    c = json.loads(res.stdout)["comparison"]
    m = c["metrics"]["rms_speed_m_s"]
    assert m["delta"] == pytest.approx(m["b"] - m["a"]) and m["b"] > 3 * m["a"]  # b is reversed
    text = runner.invoke(app, ["analyze", str(a), "--compare", str(b), "-c", str(CIRCLE)])
    assert "Compared (headline)" in text.stdout and "RMS speed" in text.stdout


# --- Flight Review ---------------------------------------------------------------------------


class _Review(http.server.BaseHTTPRequestHandler):
    """download?log=good (a real log), cut (Content-Length larger than the body), text, else 404."""

    log_bytes = b""
    hits: list[str] = []

    def do_GET(self) -> None:  # noqa: N802 - http.server's name
        self.hits.append(self.path)
        log = self.path.split("log=", 1)[-1]
        if not self.path.startswith("/fr/download?") or log not in ("good", "cut", "text"):
            self.send_error(404, "Not Found")
            return
        body = {"good": self.log_bytes, "cut": self.log_bytes[:50_000], "text": b"<html>no</html>"}[
            log
        ]
        self.send_response(200)
        self.send_header("Content-Length", str(len(self.log_bytes) if log == "cut" else len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args: object) -> None:
        pass


@pytest.fixture(scope="module")
def review_server(ulog_samples) -> Iterator[str]:
    _Review.log_bytes = (ulog_samples / V115).read_bytes()
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _Review)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_address[1]}/fr"
    server.shutdown()
    server.server_close()


def test_review_id_downloads_into_the_cache_once(review_server, tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("QUADTUNE_REVIEW_URL", review_server)
    cache = tmp_path / "cache"
    _Review.hits.clear()
    res = runner.invoke(app, ["analyze", "review:good", "--cache-dir", str(cache), "--json"])
    assert res.exit_code == 0, res.output
    assert (cache / "good.ulg").read_bytes() == _Review.log_bytes
    assert json.loads(res.stdout)["n_samples"] > 0
    url = f"{review_server}/plot_app?log=good"
    again = runner.invoke(app, ["analyze", url, "--cache-dir", str(cache), "--json"])
    assert again.exit_code == 0, again.output
    assert _Review.hits == ["/fr/download?log=good"]  # the second run read the cache


@pytest.mark.parametrize(
    ("log_id", "code", "words"),
    [("missing", 3, "HTTP 404"), ("cut", 5, "download cut"), ("text", 4, "not a ULog")],
)
def test_review_failures_name_the_url(review_server, tmp_path, log_id, code, words) -> None:
    cache = tmp_path / "cache"
    url = f"{review_server}/download?log={log_id}"
    res = runner.invoke(app, ["analyze", url, "--cache-dir", str(cache)])
    assert res.exit_code == code, res.output
    assert res.stderr.startswith(f"error: {url}: ") and words in res.stderr
    assert "Traceback" not in res.output
    assert not list(cache.glob("*")), "nothing half-written is left in the cache"
    via_flag = runner.invoke(
        app,
        ["analyze", f"review:{log_id}", "--review-url", review_server, "--cache-dir", str(cache)],
    )
    assert via_flag.exit_code == code


# --- errors before work -----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("option", "kind", "words"),
    [
        ("--html", "dir", "the --html report is not a regular file (a directory)"),
        ("--csv", "dir", "the --csv table is not a regular file (a directory)"),
        ("--out", "file", "the --out directory is not a directory (a regular file)"),
        ("--html", "under_file", "cannot create the --html report"),
        ("--parquet", "under_file", "cannot create the --parquet table"),
    ],
)
def test_bad_output_paths_fail_before_any_work(ulog_samples, tmp_path, option, kind, words) -> None:
    existing = tmp_path / "existing.txt"
    existing.write_text("x")
    target = {"dir": tmp_path, "file": existing, "under_file": existing / "r.html"}[kind]
    res = runner.invoke(app, ["analyze", str(ulog_samples / V116), option, str(target)])
    assert res.exit_code == 2, res.output
    assert res.stderr.count("\n") == 1 and res.stderr.startswith(f"error: {target}: ")
    assert words in res.stderr and res.stdout == ""


def test_a_directory_as_the_log_says_so(flights, tmp_path) -> None:
    res = runner.invoke(app, ["analyze", str(flights), "--html", str(tmp_path / "r.html")])
    assert res.exit_code == 2 and "takes one log" in res.stderr
    res = runner.invoke(app, ["analyze", str(flights / "a.ulg"), "--compare", str(flights)])
    assert res.exit_code == 3 and f"error: {flights}: is a directory" in res.stderr
    empty = tmp_path / "empty"
    empty.mkdir()
    res = runner.invoke(app, ["analyze", str(empty)])
    assert res.exit_code == 3 and "is a directory with no .ulg file" in res.stderr
    shutil.rmtree(empty)
