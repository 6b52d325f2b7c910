"""What upload refuses before it contacts a vehicle: URLs, timeouts, output paths, files, maps,
plans. Each case gives one ``error:`` line and a documented exit code (in-process CLI, no
sockets except where a URL must fail to resolve)."""

from __future__ import annotations

import math
import os
import struct

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from quadtune.cli import app
from quadtune.core.errors import ConfigError
from quadtune.mavlink import paramfile
from quadtune.mavlink.parammap import Planned, check_plan, load_param_map
from quadtune.mavlink.params import INT32, REAL32, TYPE_NAMES, UINT8

CONFIG = "gains: {k_f: 2.5}\ntrim: {hover_thrust: 0.42}\n"


@pytest.fixture
def cfg(tmp_path):
    p = tmp_path / "scenario.yaml"
    p.write_text(CONFIG)
    return p


def cli(*args: str) -> tuple[int, str, str]:
    """(exit code, stdout, the one error line or ''); never a traceback, at most one error."""
    r = CliRunner().invoke(app, list(args))
    if r.exception is not None and not isinstance(r.exception, SystemExit):
        raise r.exception
    errors = [ln for ln in r.stderr.splitlines() if ln.startswith("error: ")]
    assert len(errors) <= 1 and "Traceback" not in r.stderr, r.stderr
    assert not errors or r.stderr.strip().endswith(errors[0])  # the error line comes last
    return r.exit_code, r.stdout, errors[0][7:] if errors else ""


# --- links and timeouts --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("url", "code", "want"),
    [
        ("foo:bar", 2, "--connect 'foo:bar': expected udpin:HOST:PORT (udpin:0.0.0.0:14550"),
        ("udpout:127.0.0.1:99999", 2, "expected udpout:HOST:PORT with a port in 1..65535"),
        ("udpin:0.0.0.0", 2, "expected udpin:HOST:PORT with a port in 1..65535"),
        ("/dev/ttyUSB0,fast", 2, "expected a baud rate after ',', found 'fast'"),
        ("udpout:no-such-host.invalid:14550", 9, "cannot resolve host 'no-such-host.invalid'"),
    ],
)
def test_bad_urls_are_one_line_with_the_forms_that_work(cfg, url, code, want):
    got, _out, msg = cli("upload", str(cfg), "--connect", url, "--yes", "--timeout", "0.1")
    assert got == code and want in msg


@pytest.mark.parametrize("value", ["inf", "nan", "0", "-1", "1e9"])
def test_timeouts_that_cannot_end_or_cannot_wait_are_refused(cfg, value):
    code, _out, msg = cli("upload", str(cfg), "--connect", "udpin:127.0.0.1:9", "--timeout", value)
    assert code == 2 and msg.startswith("--timeout: expected seconds from 0.05 to 600")


# --- output files --------------------------------------------------------------------------------


def test_offline_export_says_what_it_wrote_and_nothing_else(cfg, tmp_path):
    out = tmp_path / "planned.params"
    code, stdout, msg = cli("upload", str(cfg), "--export", str(out))
    assert code == 0, msg
    assert stdout.splitlines() == [f"exported 18 parameter(s) to {out}"]
    assert "vehicle" not in stdout and "no parameters to change" not in stdout
    assert len(paramfile.read(out)) == 18


def test_export_with_a_vehicle_needs_dry_run(cfg, tmp_path):
    out = tmp_path / "planned.params"
    code, _o, msg = cli("upload", str(cfg), "--export", str(out), "--connect", "udpin:127.0.0.1:9")
    assert code == 2 and "never to the vehicle: add --dry-run" in msg and not out.exists()


def test_output_directories_are_checked_first(cfg, tmp_path):
    code, _o, msg = cli("upload", str(cfg), "--export", str(tmp_path / "nope" / "x.params"))
    assert code == 2 and "does not exist" in msg
    code, _o, msg = cli("upload", str(cfg), "--connect", "udpin:127.0.0.1:9", "--backup",
                        str(tmp_path))  # fmt: skip
    assert code == 2 and "is a directory" in msg


def test_restore_refuses_a_fifo_without_waiting_on_it(tmp_path):
    fifo = tmp_path / "backup.params"
    os.mkfifo(fifo)
    code, _o, msg = cli("upload", "--restore", str(fifo), "--connect", "udpin:127.0.0.1:9")
    assert code == 2 and msg == f"{fifo}: the parameter file is not a regular file (a FIFO)"


# --- .params files -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("1\t1\tTRJ_K_F\t1e39\t9\n", "expected a finite REAL32"),
        ("1\t1\tTRJ_K_F\tnan\t9\n", "expected a finite REAL32"),
        ("1\t1\tX\t300\t1\n", "300 does not fit in UINT8 (8 bits)"),
        ("1\t1\tX\t-1\t5\n", "-1 does not fit in UINT32"),
    ],
)
def test_restore_plan_values_are_checked_before_connecting(tmp_path, text, match):
    p = tmp_path / "f.params"
    p.write_text(text)
    code, _o, msg = cli("upload", "--restore", str(p), "--connect", "udpin:127.0.0.1:9")
    assert code == 2 and match in msg and msg.endswith("(nothing written)")


def test_params_file_size_is_bounded(tmp_path):
    p = tmp_path / "big.params"
    p.write_bytes((b"# " + b"x" * 200 + b"\n") * (paramfile.MAX_FILE_BYTES // 200 + 10))
    with pytest.raises(ConfigError, match="the limit is 1048576 bytes"):
        paramfile.read(p)


names = st.text(st.characters(min_codepoint=0x21, max_codepoint=0x7E), min_size=1, max_size=16)
int_types = st.sampled_from(sorted(t for t in TYPE_NAMES if t != REAL32))


@st.composite
def entries(draw):
    """Entries a plan may hold: any wire type, values that fit, finite float32."""
    ptype = draw(st.sampled_from(sorted(TYPE_NAMES)))
    if ptype == REAL32:
        value = draw(st.floats(width=32, allow_nan=False, allow_infinity=False))
    else:
        fmt = {1: "B", 2: "b", 3: "H", 4: "h", 5: "I", 6: "i"}[ptype]
        bits = struct.calcsize(fmt) * 8
        lo, hi = (0, 2**bits - 1) if fmt.isupper() else (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1)
        value = draw(st.integers(lo, hi))
    return paramfile.ParamEntry(draw(st.integers(0, 255)), draw(st.integers(0, 255)),
                                draw(names), value, ptype)  # fmt: skip


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(entries(), min_size=1, max_size=12, unique_by=lambda e: e.name), st.text())
def test_whatever_export_writes_restore_reads(items, header):
    text = paramfile.dumps(items, header)
    back = paramfile.loads(text)
    assert [(e.system, e.component, e.name, e.param_type) for e in back] == [
        (e.system, e.component, e.name, e.param_type) for e in items
    ]
    for a, b in zip(items, back, strict=True):
        same = struct.pack("<f", a.value) == struct.pack("<f", b.value)
        assert same if a.param_type == REAL32 else a.value == b.value
    check_plan([Planned(e.name, e.value, e.param_type) for e in back], limits=False)


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=300))
def test_params_parser_answers_any_text_with_entries_or_one_config_error(text):
    try:
        paramfile.loads(text)
    except ConfigError as exc:
        assert "\n" not in str(exc) and len(str(exc)) < 400


# --- plans and ranges ----------------------------------------------------------------------------


def test_check_plan_lists_every_problem_at_once():
    plan = [
        Planned("TRJ_K_F", math.inf, REAL32, "gains.k_f"),
        Planned("BAD\tNAME", 1.0, REAL32),
        Planned("TRJ_DIR", 2**31, INT32),
        Planned("P8", 256, UINT8),
        Planned("P8", 1, UINT8),
    ]
    with pytest.raises(ConfigError) as err:
        check_plan(plan, where="x.params")
    msg = str(err.value)
    assert msg.startswith("x.params: gains.k_f (TRJ_K_F): expected a finite REAL32")
    assert "\n" not in msg
    assert "printable ASCII" in msg and "2147483648 does not fit in INT32" in msg
    assert "256 does not fit in UINT8" in msg and "P8 planned twice" in msg


def test_px4_published_limits_apply_even_where_the_map_allows_more(cfg, tmp_path):
    m = tmp_path / "wide.yaml"
    m.write_text("params:\n  - {name: MPC_THR_HOVER, field: trim.hover_thrust, type: REAL32, "
                 "min: 0.0, max: 1.0}\n")  # fmt: skip
    code, _o, msg = cli("upload", str(cfg), "--map", str(m), "--export", str(tmp_path / "o"),
                        "--set", "trim.hover_thrust=0.9")  # fmt: skip
    assert code == 2
    assert "trim.hover_thrust (MPC_THR_HOVER): 0.9 is outside PX4's published range 0.1..0.8" in msg


# --- maps ----------------------------------------------------------------------------------------

BOMB = (
    'a: &a ["x","x","x","x","x","x","x","x","x"]\nb: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]\n'
    "c: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]\nd: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c]\n"
    "e: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d]\nf: &f [*e,*e,*e,*e,*e,*e,*e,*e,*e]\nparams: [*f]\n"
)
ENTRY = "params:\n  - {name: TRJ_K_F, field: gains.k_f, type: REAL32"
NAMED = 'params:\n  - {name: "TRJ%sK", field: gains.k_f, type: REAL32}\n'
KEY0 = r"params\[0\]"
NOT_UTF8 = r"map is not UTF-8 text \(byte 0xff at offset \d+, line 2\)"
BIG_MIN = KEY0 + r"\.min: expected a finite .*, got an integer of about 401 digits"


@pytest.mark.parametrize(
    ("data", "match"),
    [
        (ENTRY.encode() + b", unit: \xff}\n", NOT_UTF8),
        ((ENTRY + ", min: " + "9" * 400 + "}\n").encode(), BIG_MIN),
        ((ENTRY + ", min: " + "9" * 5000 + "}\n").encode(), "a value cannot be read"),
        (b"params: " + b"[" * 1000 + b"]" * 1000, "nested deeper than 50 levels"),
        (BOMB.encode(), "more than 100000 values once aliases are expanded"),
        (b"params: &r [*r]\n", "an alias refers to itself"),
        ((ENTRY + ", min: .nan}\n").encode(), KEY0 + r"\.min: expected a finite .*, got nan"),
        ((NAMED % "\\t").encode(), KEY0 + r"\.name: expected printable ASCII"),
        ((NAMED % "\\n").encode(), KEY0 + r"\.name: expected printable ASCII"),
    ],
)  # fmt: skip
def test_bad_maps_give_one_error_naming_the_file_and_key(tmp_path, data, match):
    m = tmp_path / "m.yaml"
    m.write_bytes(data)
    with pytest.raises(ConfigError, match=match) as err:
        load_param_map(m)
    assert str(err.value).startswith(f"{m}: ") and "\n" not in str(err.value)
    assert len(str(err.value)) < 300


def test_map_with_a_bom_and_a_fifo_map(tmp_path):
    m = tmp_path / "bom.yaml"
    m.write_bytes(b"\xef\xbb\xbf" + ENTRY.encode() + b"}\n")
    assert [e.name for e in load_param_map(m)] == ["TRJ_K_F"]
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match="the parameter map is not a regular file"):
        load_param_map(fifo)


@settings(
    max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.text(max_size=200))
def test_any_map_text_gives_entries_or_one_config_error(tmp_path, text):
    m = tmp_path / "m.yaml"
    m.write_text("params:\n" + text)
    try:
        load_param_map(m)
    except ConfigError as exc:
        assert str(exc).startswith(f"{m}: ") and "\n" not in str(exc)


# --- one stderr grammar: notes and warnings, one final error; the prompt ends its line -----------


def _with_fake_vehicle(monkeypatch, hover_thrust_set: bool = False):
    """``upload --connect fake:`` through the CLI, against the in-memory vehicle."""
    import functools

    from helpers.fake_link import FakeLink, FakeParam, FakeVehicle

    from quadtune.commands import upload as up
    from quadtune.mavlink.params import encode

    params = {
        e.name: FakeParam(encode(0 if e.param_type == INT32 else 1.0, e.param_type), e.param_type)
        for e in load_param_map()
    }
    vehicle = FakeVehicle(params)
    link = FakeLink(vehicle, heartbeat_period_s=0.05)
    real = up.upload_config
    factory = functools.partial(real, link_factory=lambda _u: link)
    monkeypatch.setattr(up, "upload_config", factory)
    return vehicle


def test_a_skipped_field_is_one_note_on_stderr_only(tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("gains: {k_f: 2.5}\ntrim: {hover_thrust: null}\n")
    out = tmp_path / "planned.params"
    r = CliRunner().invoke(app, ["upload", str(cfg), "--export", str(out)])
    assert r.exit_code == 0, r.output
    note = "note: skipped MPC_THR_HOVER: trim.hover_thrust is not set"
    assert r.stderr.splitlines() == [note]
    assert r.stdout.splitlines() == [f"exported 17 parameter(s) to {out}"]


def test_every_stderr_line_is_a_note_a_warning_or_the_last_error(cfg, monkeypatch):
    _with_fake_vehicle(monkeypatch)
    r = CliRunner().invoke(app, ["upload", str(cfg), "--connect", "fake:", "--yes"])
    assert r.exit_code == 0, r.output
    lines = r.stderr.splitlines()
    assert lines and all(ln.startswith(("note: ", "warning: ")) for ln in lines), lines


@pytest.mark.parametrize("answer", ["n\n", ""])  # declined, and end of input
def test_the_prompt_ends_its_line_before_the_error(cfg, monkeypatch, answer):
    _with_fake_vehicle(monkeypatch)
    r = CliRunner().invoke(app, ["upload", str(cfg), "--connect", "fake:"], input=answer)
    assert r.exit_code == 1, r.output
    lines = r.stderr.splitlines()
    assert lines[-2] == "write 18 parameter(s)? [y/N]: "  # the prompt, on a line of its own
    assert lines[-1] == "error: cancelled at the prompt: nothing written"


def test_json_stdout_is_json_or_nothing_with_the_prompt(cfg, monkeypatch):
    import json

    _with_fake_vehicle(monkeypatch)
    r = CliRunner().invoke(app, ["upload", str(cfg), "--connect", "fake:", "--json"], input="n\n")
    doc = json.loads(r.stdout)  # the whole of stdout: no stray space from the prompt
    assert r.exit_code == 1 and doc["cancelled"] is True and doc["exit_code"] == 1
    r = CliRunner().invoke(app, ["upload", str(cfg), "--connect", "fake:", "--json"], input="y\n")
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["verified"] is True
    assert all(ln.startswith(("note: ", "write 18")) for ln in r.stderr.splitlines()), r.stderr
