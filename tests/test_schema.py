"""The schema layer (hssv_casadi/schema.py) and every reader of files read back: run folders,
gain files, scenario and sweep TOML, manifests. Each test is a class of defect (a bool
taken as a number, a tampered array, an unknown npz member, a deep document), tried on
many inputs by hypothesis; every refusal must be a FileFormatError naming the file and the
field, never another exception, and never a silently accepted file."""

import io
import json
import math
import shutil
import tracemalloc
import zipfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import hssv_casadi as hc
from hssv_casadi import controllers, schema
from hssv_casadi.errors import FileFormatError, HssvError
from hssv_casadi.gains import read_gain_file
from hssv_casadi.runtime import runs
from hssv_casadi.scenario_files import SCENARIO, load_scenario, parse_scenario
from hssv_casadi.studies.configs import load_config

FAST = settings(max_examples=40, deadline=None, database=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])

#: Values that are never a number, however Python's float() or numpy would take them.
_TEXT = st.text(st.characters(blacklist_categories=("Cs",)), max_size=5)   # encodable
NOT_NUMBERS = st.one_of(st.booleans(), _TEXT, st.none(),
                        st.lists(st.floats(-1, 1), max_size=3),
                        st.dictionaries(_TEXT, st.integers(-99, 99), max_size=2))
#: JSON-like values of any shape (what a hand-edited file may hold).
JSONISH = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(), st.floats(allow_nan=False),
              st.text(max_size=8)),
    lambda kids: st.one_of(st.lists(kids, max_size=4),
                           st.dictionaries(st.text(max_size=6), kids, max_size=4)),
    max_leaves=12)


# ------------------------------------------------------------------------------------------
# The specs


@FAST
@given(NOT_NUMBERS)
def test_a_number_is_never_a_bool_a_string_or_a_list(value):
    for spec in (schema.Real(), schema.POSITIVE, schema.Integer()):
        with pytest.raises(FileFormatError, match=r"^f: a\.b = "):
            schema.check(spec, value, "f", "a.b")


@FAST
@given(st.one_of(st.floats(), st.integers()))
def test_real_accepts_exactly_the_finite_numbers_of_sane_magnitude(v):
    try:
        ok = math.isfinite(float(v)) and abs(float(v)) <= 1e12
    except OverflowError:                       # an int beyond the floats
        ok = False
    if ok:
        assert schema.check(schema.Real(), v, "f", "x") == float(v)
    else:
        with pytest.raises(FileFormatError, match="x = "):
            schema.check(schema.Real(), v, "f", "x")


@FAST
@given(st.floats(allow_nan=False, allow_infinity=False, min_value=-10, max_value=10))
def test_integer_refuses_floats(v):
    with pytest.raises(FileFormatError, match="an integer"):
        schema.check(schema.Integer(), v, "f", "n")


@FAST
@given(st.lists(st.lists(st.one_of(st.floats(-1, 1), NOT_NUMBERS), min_size=4, max_size=4),
                min_size=2, max_size=2))
def test_array_entries_are_numbers_only(rows):
    spec = schema.Array(((2, 4),))
    bad = any(isinstance(v, (bool, str, list, dict)) or v is None for r in rows for v in r)
    if bad:
        with pytest.raises(FileFormatError, match=r"K"):
            schema.check(spec, rows, "f", "K")
    else:
        assert schema.check(spec, rows, "f", "K").shape == (2, 4)


@FAST
@given(st.text(min_size=1, max_size=10).filter(lambda k: k not in ("a", "b")))
def test_an_unknown_key_is_refused_by_name(key):
    spec = schema.Table({"a": schema.Real(), "b": schema.Real()})
    with pytest.raises(FileFormatError) as exc:
        schema.check(spec, {"a": 1.0, key: 2.0}, "f.toml", "t")
    assert exc.value.file == "f.toml" and exc.value.field.startswith("t.")
    assert "unknown key" in str(exc.value)


def test_conflicting_keys_are_refused_by_name():
    spec = schema.Table({"values": schema.Unread(), "low": schema.Real(),
                         "high": schema.Real()}, exclusive=((("values",), ("low", "high")),))
    with pytest.raises(FileFormatError, match=r"r\.low = 0\.0 .*not given beside 'values'"):
        schema.check(spec, {"values": [1], "low": 0.0, "high": 1.0}, "f", "r")


@FAST
@given(st.text(max_size=60))
def test_any_text_is_json_or_a_file_format_error(text):
    try:
        data = schema.parse_json(text, "x.json")
    except FileFormatError as exc:
        assert "x.json" in str(exc) and "\n" not in str(exc)
    else:
        assert schema.depth(data) <= schema.MAX_DEPTH


@FAST
@given(st.text(max_size=60))
def test_any_text_is_toml_or_a_file_format_error(text):
    try:
        schema.parse_toml(text, "x.toml")
    except FileFormatError as exc:
        assert "x.toml" in str(exc) and "\n" not in str(exc)


@pytest.mark.parametrize("text", ["[" * 100_000 + "]" * 100_000, "[" * 40 + "]" * 40,
                                  '{"a": ' * 50 + "1" + "}" * 50, "NaN", "[Infinity]",
                                  '{"K": 1, "K": 2}', "1" * 5000])
def test_deep_nan_duplicate_and_huge_json_is_refused(text):
    with pytest.raises(FileFormatError, match="x.json"):
        schema.parse_json(text, "x.json")


def test_deep_toml_is_refused():
    with pytest.raises(FileFormatError, match=f"at most {schema.MAX_DEPTH} levels"):
        schema.parse_toml("a = " + "[" * 40 + "]" * 40, "x.toml")
    with pytest.raises(FileFormatError, match="x.toml"):
        schema.parse_toml("a = " + "[" * 5000 + "]" * 5000, "x.toml")


def test_text_files_are_utf8_and_bounded(tmp_path):
    p = tmp_path / "a.toml"
    p.write_bytes(b"name = \"\xff\"\n")
    with pytest.raises(FileFormatError, match=r"a\.toml.*offset 8.*UTF-8"):
        schema.load_toml(p)
    p.write_bytes(b" " * 2000)
    with pytest.raises(FileFormatError, match="at most 1000 bytes"):
        schema.read_text(p, "file", max_bytes=1000)
    with pytest.raises(FileFormatError, match="an existing file"):
        schema.read_text(tmp_path, "file")


# ------------------------------------------------------------------------------------------
# Scenario and sweep TOML


#: (table or "", key) of every number of the scenario schema.
SCENARIO_NUMBERS = [("", k) for k in ("t_final", "dt")] + [
    (t, k) for t, spec in SCENARIO.fields.items() if isinstance(spec, schema.Table)
    for k, s in spec.fields.items() if isinstance(s, schema.Real)]


@FAST
@given(st.sampled_from(SCENARIO_NUMBERS), NOT_NUMBERS)
def test_scenario_numbers_are_never_coerced(where, value):
    table, key = where
    doc = {"name": "s", "controller": "ladrc"}
    if table:
        doc[table] = {key: value}
    else:
        doc[key] = value
    field = f"{table}.{key}" if table else key
    with pytest.raises(FileFormatError, match=rf"^s\.toml: {field} = "):
        parse_scenario(doc, "s.toml")


@pytest.mark.parametrize("toml, field", [
    ("t_final = true", "t_final"), ("[actuators]\ndelta_max_deg = true", "actuators.delta_max_deg"),
    ("x0 = [0.1, 0, 0, \"0\"]", r"x0\[3\]"), ("x0 = \"0.1\"", "x0"), ("dt = 0", "dt"),
    ("controller = 1", "controller"), ("[ladrc]\npreset = [\"depth\"]", "ladrc.preset"),
    ("[vehicle]\nV = 1979-05-27", "vehicle.V"), ("[vehicle]\nspeed = 80.0", "vehicle.speed"),
    ("[profile]\nspeed = [[0, true], [1, 60]]", "profile.speed"),
    ("description = 3", "description"), ("[vehicle]\nV = -80.0", "Vehicle.V"),
])
def test_scenario_file_refusals_name_the_file_and_key(tmp_path, toml, field):
    p = tmp_path / "s.toml"
    p.write_text('name = "s"\n' + toml + "\n")
    with pytest.raises(FileFormatError, match=rf"s\.toml: {field} = "):
        load_scenario(p)


SWEEP = """
[sweep]
t_final = 0.2
[controller]
kind = "pp"
[samples]
kind = "grid"
[samples.parameters]
"vehicle.V" = {low = 70.0, high = 80.0, n = 3}
"""
#: (text to replace, replacement with a value of the wrong type or a conflicting key, field)
SWEEP_EDITS = [
    ("t_final = 0.2", "t_final = true", "sweep.t_final"),
    ("t_final = 0.2", "t_final = 0.2\nchunk_size = 2.0", "sweep.chunk_size"),
    ("t_final = 0.2", "t_final = 0.2\nworkers = true", "sweep.workers"),
    ("t_final = 0.2", "t_final = 0.2\nsettling = 1", "sweep.settling"),
    ("t_final = 0.2", "t_final = 0.2\nx0 = \"0\"", "sweep.x0"),
    ('kind = "pp"', 'kind = "ladrc"\nb = true', "controller.b"),
    ('kind = "pp"', 'kind = "gain"\nK = "[[0,0,0,0],[0,0,0,0]]"', "controller.K"),
    ("n = 3}", "n = 3, values = [70.0]}", r'samples.parameters."vehicle.V".low'),  # beside values
    ("n = 3}", "n = true}", r'samples.parameters."vehicle.V".n'),
    ("low = 70.0", "low = false", r'samples.parameters."vehicle.V".low'),
    ('kind = "grid"', 'kind = "grid"\nseed = 1.5', "samples.seed"),
    ('[samples]', '[base]\n"vehicle.V" = [1]\n[samples]', r'base."vehicle.V"'),
    ('kind = "pp"', 'kind = "mpc"\n[controller.mpc]\nperiod = "0.01"', "controller.mpc.period"),
    ('kind = "pp"', 'kind = "mpc"\n[controller.mpc]\nhorizon = 2.0', "controller.mpc.horizon"),
    # sizes bounded before allocation: 10**12 samples were a MemoryError or ran on for ever
    ("n = 3}", "n = 1000000000000}", r"\[samples\.parameters\] n"),
    ('kind = "grid"', 'kind = "random"\nn = 1000000000000', r"\[samples\] n"),
]


@pytest.mark.parametrize("old, new, field", SWEEP_EDITS)
def test_sweep_toml_types_and_conflicts_are_refused_by_name(tmp_path, old, new, field):
    p = tmp_path / "c.toml"
    assert old in SWEEP
    p.write_text(SWEEP.replace(old, new, 1))
    with pytest.raises(FileFormatError, match=rf"c\.toml: {field} = "):
        load_config(p)


@FAST
@given(st.sampled_from(["t_final", "dt", "chunk_size", "threads", "workers"]), NOT_NUMBERS)
def test_sweep_numbers_are_never_coerced(tmp_path, key, value):
    p = tmp_path / "c.toml"
    p.write_text(SWEEP.replace("t_final = 0.2", f"t_final = 0.2\n{key} = {_toml(value)}"
                               if key != "t_final" else f"t_final = {_toml(value)}"))
    with pytest.raises(FileFormatError, match=rf"sweep\.{key} = "):
        load_config(p)


def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if v is None:
        return '"none"'
    if isinstance(v, str):
        return '"' + "".join(c if 0x20 <= ord(c) != 0x7f and c not in '"\\' else
                             f"\\u{ord(c):04x}" for c in v) + '"'
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml(k)} = {x}" for k, x in v.items()) + "}"
    return json.dumps(v)


# ------------------------------------------------------------------------------------------
# Gain files


@FAST
@given(JSONISH)
def test_any_gain_document_is_a_gain_or_a_file_format_error(tmp_path, doc):
    p = tmp_path / "K.json"
    p.write_text(json.dumps(doc))
    try:
        gf = read_gain_file(p)
    except FileFormatError as exc:
        assert str(p) in str(exc)
    else:
        assert gf.K.shape in ((2, 4), (2, 6)) and np.all(np.isfinite(gf.K))


@pytest.mark.parametrize("doc, field", [
    ({"K": [[True, 0, 0, 0], [0, 0, 0, 0]]}, r"K\[0, 0\]"),
    ({"K": [[0] * 4, [0] * 4], "vehicle": {"V": True, "sigma": 0.03,
                                           "convention": "consistent"}}, "vehicle.V"),
    ({"K": [[0] * 4, [0] * 4], "delta_f": [0.1, 0.0]}, "delta_f"),
    ({"K": [[0] * 4, [0] * 4], "x_ref": "0"}, "x_ref"),
    ({"K": [[0] * 4, [0] * 4], "K_columns": ["z", "w", "q", "theta", "dc", "df"]},
     "K_columns"),
    ({"K": [[0] * 6, [0] * 6], "delta_ff": [0.1, True]}, r"delta_ff\[1\]"),
    ("[[0,0,0,0],[0,0,0,0]]", ""),                 # a string, not a matrix
])
def test_gain_file_refusals_name_the_field(tmp_path, doc, field):
    p = tmp_path / "K.json"
    p.write_text(json.dumps(doc))
    where = f": {field}" if field else ""
    with pytest.raises(FileFormatError, match=rf"gain file .*K\.json{where} = "):
        read_gain_file(p)


def test_the_law_offsets_and_the_roa_law_use_the_one_reader(tmp_path):
    from hssv_casadi.studies.saturation import gain_file_law

    p = tmp_path / "K.json"
    p.write_text(json.dumps({"K": [[0.0] * 6] * 2, "delta_ff": [0.01, 0.02],
                             "x_ref": [0.0] * 6}))
    assert gain_file_law(p)["delta_ff"] == (0.01, 0.02)
    p.write_text(json.dumps({"K": [[0.0] * 6] * 2, "delta_ff": [0.01, "0.02"]}))
    with pytest.raises(FileFormatError, match=r"delta_ff\[1\]"):
        gain_file_law(p)


# ------------------------------------------------------------------------------------------
# Run folders


@pytest.fixture(scope="module")
def saved(tmp_path_factory, model):
    res = model.simulate(hc.Params(K=controllers.lqr_rate().K), x0=(0.05, 0, 0, 0),
                         t_final=0.05)
    folder = tmp_path_factory.mktemp("run")
    hc.save_run(folder, res, controller="lqr-rate", model=model)
    return folder


@pytest.fixture
def run(saved, tmp_path):
    return _fresh(saved, tmp_path)


def _fresh(saved, tmp_path):
    """A copy of the saved run (anew for each hypothesis example)."""
    d = tmp_path / "run"
    shutil.rmtree(d, ignore_errors=True)
    shutil.copytree(saved, d)
    return d


def _arrays(folder):
    with np.load(folder / "trajectory.npz") as z:
        return {k: z[k] for k in z.files}


def _resave(folder, arrays, *, rehash=True, extra=None):
    """Write ``arrays`` as trajectory.npz (with ``extra`` members), and, with ``rehash``,
    the hash summary.json records recomputed: a tamperer who knows the format."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays, **(extra or {}))
    (folder / "trajectory.npz").write_bytes(buf.getvalue())
    if rehash:
        s = json.loads((folder / "summary.json").read_text())
        s["sha256"]["arrays"] = schema.arrays_sha256(arrays)
        (folder / "summary.json").write_text(json.dumps(s))


def _edit_summary(folder, change, rehash=False):
    s = json.loads((folder / "summary.json").read_text())
    change(s)
    if rehash and "sha256" in s:
        s["sha256"]["summary"] = schema.json_sha256({k: v for k, v in s.items()
                                                     if k != "sha256"})
    (folder / "summary.json").write_text(json.dumps(s))


def test_a_saved_run_records_its_hashes_and_reloads(run):
    s = json.loads((run / "summary.json").read_text())
    assert set(s["sha256"]) == {"format", "arrays", "summary"}
    back = hc.load_run(run)
    assert back.result.states.flags.writeable
    assert back.result.state_names == tuple(s["provenance"]["x0_states"])


def test_a_run_that_recorded_nothing_reloads_and_a_planted_trajectory_is_refused(tmp_path, run):
    d = tmp_path / "empty"
    hc.save_run(d, None, runs.run_summary(None, diverged_at_s=0.0))
    back = hc.load_run(d)
    assert back.result is None and back.diverged_at_s == 0.0
    shutil.copy(run / "trajectory.npz", d / "trajectory.npz")
    with pytest.raises(FileFormatError, match="no trajectory"):
        hc.load_run(d)


@settings(FAST, max_examples=15)
@given(st.sampled_from(["time", "states", "signals"]), st.integers(0, 10**6),
       st.sampled_from([math.nan, math.inf, 1e-3, -7.0]))
def test_any_edited_array_entry_is_refused(saved, tmp_path, key, where, value):
    run = _fresh(saved, tmp_path)
    a = _arrays(run)
    flat = a[key].reshape(-1)
    i = where % flat.size
    flat[i] = flat[i] + value if np.isfinite(value) else value
    _resave(run, a, rehash=False)
    with pytest.raises(FileFormatError, match=r"trajectory\.npz.*SHA-256"):
        hc.load_run(run)
    if not np.isfinite(value):            # the hash recomputed: the check of values remains
        _resave(run, a)
        with pytest.raises(FileFormatError, match=rf"trajectory\.npz: {key}\[\d+\] = "):
            hc.load_run(run)
    elif key == "time":                   # and so does the check of the time grid
        _resave(run, a)
        with pytest.raises(FileFormatError, match=r"trajectory\.npz: time"):
            hc.load_run(run)


@pytest.mark.parametrize("tamper, match", [
    (lambda a: a.update(signals=a["signals"][:-1]), r"signals shape"),
    (lambda a: a.update(states=a["states"].astype(complex)), r"states dtype"),
    (lambda a: a.update(states=a["states"].astype(np.float32)), r"states dtype"),
    (lambda a: a.update(time=a["time"].astype(object)), r"time dtype"),
    (lambda a: a.update(state_names=a["state_names"][::-1].copy()), r"state_names"),
    (lambda a: a.update(states=a["states"][:, :6]), r"state_names|states shape"),
    (lambda a: a.pop("signals"), r"signals"),
    (lambda a: a.update(time=a["time"][::-1].copy()), r"time\[0\]|time\[1\]"),
])
def test_inconsistent_arrays_are_refused_even_with_a_valid_hash(run, tamper, match):
    a = _arrays(run)
    tamper(a)
    buf = io.BytesIO()
    np.savez_compressed(buf, **a)
    (run / "trajectory.npz").write_bytes(buf.getvalue())
    _edit_summary(run, lambda s: s["sha256"].update(arrays=schema.arrays_sha256(a)))
    with pytest.raises(FileFormatError, match=match):
        hc.load_run(run)


@pytest.mark.parametrize("change, match", [
    (lambda s: s["provenance"]["params"]["K"][0].__setitem__(0, 1.0), "sha256.summary"),
    (lambda s: s["provenance"]["params"]["vehicle"].update(V=60.0), "sha256.summary"),
    (lambda s: s.update(diverged_at_s=0.01), "sha256.summary"),
    (lambda s: s.pop("sha256"), "re-save"),
    (lambda s: s["sha256"].update(format="hssv_casadi run 1"), "re-save"),
    (lambda s: s["provenance"].update(record_every=True), "provenance.record_every"),
    (lambda s: s["provenance"].update(dt_s="1e-4"), "provenance.dt_s"),
    (lambda s: s["provenance"].update(speed=1), "provenance.speed"),
    (lambda s: s["provenance"]["params"]["vehicle"].update(V=True), "Vehicle.V"),
    (lambda s: s["sha256"].update(arrays=None), "no trajectory"),
])
def test_edited_summaries_are_refused_by_field(run, change, match):
    rehash = match != "sha256.summary"
    _edit_summary(run, change, rehash=rehash)
    with pytest.raises(FileFormatError, match=match):
        hc.load_run(run)


def _replace_by_folder(path):
    path.unlink()
    path.mkdir()


@pytest.mark.parametrize("damage, match", [
    (lambda d: (d / "trajectory.npz").unlink(), "missing"),
    (lambda d: (d / "trajectory.npz").write_bytes(b"not a zip"), "BadZipFile"),
    (lambda d: (d / "trajectory.npz").write_bytes((d / "trajectory.npz").read_bytes()[:-200]),
     "BadZipFile|uncorrupted"),
    (lambda d: (d / "summary.json").write_bytes(b"\xff\xfe{}"), "UTF-8"),
    (lambda d: (d / "summary.json").write_text("[" * 100_000), "levels deep"),
    (lambda d: (d / "summary.json").write_text("[1, 2]"), "a JSON object"),
    (lambda d: _replace_by_folder(d / "trajectory.npz"), "missing"),
])
def test_corrupted_folders_are_clear_errors(run, damage, match):
    damage(run)
    with pytest.raises(FileFormatError, match=match):
        hc.load_run(run)


@settings(FAST, max_examples=15)
@given(st.integers(0, 10**9), st.integers(1, 255))
def test_a_flipped_byte_is_refused_or_changes_nothing(saved, tmp_path, where, xor):
    run = _fresh(saved, tmp_path)
    orig = _arrays(run)
    for name in ("trajectory.npz", "summary.json"):
        p = run / name
        b = bytearray(p.read_bytes())
        i = where % len(b)
        b[i] ^= xor
        p.write_bytes(bytes(b))
        try:
            back = hc.load_run(run)
        except HssvError:
            pass
        else:                                   # zip metadata or JSON whitespace: harmless
            for k in ("time", "states", "signals"):
                assert np.array_equal(getattr(back.result, k), orig[k])
        b[i] ^= xor
        p.write_bytes(bytes(b))


def _bomb_member(zf, name, n_bytes):
    """A member of n_bytes zeros with an npy header, streamed (never held in memory)."""
    with zf.open(name, "w", force_zip64=True) as fh:
        header = io.BytesIO()
        np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False,
                                                      "shape": (n_bytes // 8,)})
        fh.write(header.getvalue())
        chunk = bytes(2**20)
        for _ in range(n_bytes // len(chunk)):
            fh.write(chunk)


def test_an_unknown_npz_member_is_refused_unread(run):
    p = run / "trajectory.npz"
    with zipfile.ZipFile(p, "a", compression=zipfile.ZIP_DEFLATED) as zf:
        _bomb_member(zf, "extra.npy", 32 * 2**20)
    assert p.stat().st_size < 2**20              # 32 MiB of zeros compress to ~32 KB
    tracemalloc.start()
    try:
        with pytest.raises(FileFormatError, match=r"extra\.npy.*only the members"):
            hc.load_run(run)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 4 * 2**20, peak


def test_a_member_larger_than_the_budget_is_refused_before_reading(run, monkeypatch):
    a = _arrays(run)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for k, v in a.items():
            if k != "time":
                with zf.open(k + ".npy", "w") as fh:
                    np.lib.format.write_array(fh, v)
        _bomb_member(zf, "time.npy", 16 * 2**20)
    (run / "trajectory.npz").write_bytes(buf.getvalue())
    monkeypatch.setenv("HSSV_MEMORY_BUDGET", str(2**20))
    tracemalloc.start()
    try:
        with pytest.raises(FileFormatError, match=r"time shape.*memory budget"):
            hc.load_run(run)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 4 * 2**20, peak


def test_a_member_with_more_data_than_its_header_is_refused(run):
    a = _arrays(run)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for k, v in a.items():
            data = io.BytesIO()
            np.lib.format.write_array(data, v)
            zf.writestr(k + ".npy", data.getvalue() + (b"\0" * 8 if k == "states" else b""))
    (run / "trajectory.npz").write_bytes(buf.getvalue())
    with pytest.raises(FileFormatError, match=r"states = .*as its header announces"):
        hc.load_run(run)


@pytest.mark.parametrize("header", [b"{'descr': '<f8', 'fortran_order': False, 'shape': (3,",
                                    b"{'descr': '<f8', \x1a}", b"\xff\xfe", b"(1, 2)"])
def test_a_corrupted_npy_header_is_refused(run, header):
    a = _arrays(run)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for k, v in a.items():
            data = io.BytesIO()
            np.lib.format.write_array(data, v)
            if k == "time":
                h = header.ljust(118) + b"\n"
                data = io.BytesIO(b"\x93NUMPY\x01\x00" + len(h).to_bytes(2, "little") + h)
            zf.writestr(k + ".npy", data.getvalue())
    (run / "trajectory.npz").write_bytes(buf.getvalue())
    with pytest.raises(FileFormatError, match=r"trajectory\.npz: time header"):
        hc.load_run(run)


def test_the_cli_refuses_a_tampered_run_in_one_line(run, capsys):
    from hssv_casadi.cli import main

    a = _arrays(run)
    a["states"][3, 0] = math.nan
    _resave(run, a, rehash=False)
    assert main(["plot", str(run)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("hssv: error: ") and "\n" not in err and "trajectory.npz" in err


# ------------------------------------------------------------------------------------------
# Manifests and generated files


@pytest.fixture(scope="module")
def gen(tmp_path_factory):
    from hssv_casadi.runtime.library import default_library_dir

    d = tmp_path_factory.mktemp("gen") / "generated"
    shutil.copytree(default_library_dir(), d, ignore=shutil.ignore_patterns("*.o"))
    return d


@pytest.mark.parametrize("name, load", [
    ("hssv_gen.c", "load_compiled"), ("hssv_mpc_gen.c", "load_mpc_functions")])
def test_a_generated_file_that_is_not_text_is_a_library_error(gen, name, load):
    from hssv_casadi.mpc import compiled

    fn = hc.load_compiled if load == "load_compiled" else compiled.load_mpc_functions
    good = (gen / name).read_bytes()
    (gen / name).write_bytes(b"\xff\xfe" + good)
    try:
        with pytest.raises(hc.LibraryError, match=rf"{name}: the generated C does not match"):
            fn(gen)
    finally:
        (gen / name).write_bytes(good)


@FAST
@given(st.sampled_from(["manifest.json", "mpc_manifest.json"]),
       st.sampled_from(["options", "build_id", "functions", "substeps", "graph_sha256",
                        "cflags", "new_key"]), JSONISH)
def test_a_manifest_key_of_another_type_is_a_library_error(gen, name, key, value):
    from hssv_casadi.mpc import compiled
    from hssv_casadi.runtime import artifacts

    good = (gen / name).read_text()
    m = json.loads(good)
    if key in m and type(m[key]) is type(value):
        return                                  # the same type: other checks' business
    m[key] = value
    (gen / name).write_text(json.dumps(m))
    try:
        with pytest.raises(hc.LibraryError, match=rf"{name}: .*make build"):
            (artifacts.read_manifest if name == "manifest.json" else compiled.check_manifest)(gen)
    finally:
        (gen / name).write_text(good)
