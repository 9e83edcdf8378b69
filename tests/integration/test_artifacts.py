"""Fault injection on the build artifacts: every bad file is a LibraryError naming it and
`make build`, before dlopen, never a crash (a truncated library mapped by dlopen is SIGBUS)."""

import json
import shutil
import subprocess
import sys

import pytest

import hssv_casadi as hc
from hssv_casadi.base.files import repository_root
from hssv_casadi.runtime import artifacts
from hssv_casadi.codegen import identity as codegen_info
from hssv_casadi.runtime.batch import load_batch


@pytest.fixture
def libdir(tmp_path, model):
    d = tmp_path / "gen"
    shutil.copytree(model.directory, d, ignore=shutil.ignore_patterns("*.o"))
    return d


LIBS = [(codegen_info.LIB_NAME, hc.load_compiled), (codegen_info.BATCH_LIB_NAME, load_batch)]


def _load_in_subprocess(d, loader: str):
    """Load in a child process, so that a crash (SIGBUS, SIGSEGV) shows as a signal exit."""
    code = (f"import hssv_casadi as hc\nfrom hssv_casadi.runtime.batch import load_batch\n"
            f"try:\n    {loader}({str(d)!r})\nexcept hc.LibraryError as e:\n"
            f"    print(e)\n    raise SystemExit(7)\n")
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)


@pytest.mark.parametrize("name, loader", [(codegen_info.LIB_NAME, "hc.load_compiled"),
                                          (codegen_info.BATCH_LIB_NAME, "load_batch")])
def test_truncated_library_is_refused_not_a_crash(libdir, name, loader):
    lib = libdir / name
    lib.write_bytes(lib.read_bytes()[: lib.stat().st_size // 3])
    r = _load_in_subprocess(libdir, loader)
    assert r.returncode == 7, (r.returncode, r.stderr[-2000:])
    assert name in r.stdout and "truncated" in r.stdout and "make build" in r.stdout


@pytest.mark.parametrize("name, load", LIBS)
@pytest.mark.parametrize("where", [0.5, 0.9])
def test_flipped_byte_is_refused(libdir, name, load, where):
    lib = libdir / name
    data = bytearray(lib.read_bytes())
    data[int(len(data) * where)] ^= 0x01
    lib.write_bytes(bytes(data))
    with pytest.raises(hc.LibraryError, match=rf"{name}: corrupted library.*make build"):
        load(libdir)


@pytest.mark.parametrize("name, load", LIBS)
def test_missing_or_malformed_build_record(libdir, name, load):
    rec = libdir / (name + codegen_info.BUILD_RECORD_SUFFIX)
    rec.write_text("{not json")
    with pytest.raises(hc.LibraryError, match=rf"{rec.name}: malformed build record.*make build"):
        load(libdir)
    rec.write_text(json.dumps({"sha256": 1}))
    with pytest.raises(hc.LibraryError, match=rf"{rec.name}: malformed build record"):
        load(libdir)
    rec.unlink()
    with pytest.raises(hc.LibraryError, match=rf"{rec.name}: no build record.*make build"):
        load(libdir)


@pytest.mark.parametrize("text, why", [
    ("", "not JSON"), ("{\"a\": ", "not JSON"), ("[1, 2]", "a JSON list"), ("null", "JSON NoneType"),
    ("\"manifest\"", "a JSON str"), (b"\xff\xfe\x00", "unreadable"),
])
@pytest.mark.parametrize("load", [hc.load_compiled, load_batch])
def test_malformed_manifest_names_the_file(libdir, text, why, load):
    m = libdir / "manifest.json"
    (m.write_bytes if isinstance(text, bytes) else m.write_text)(text)
    with pytest.raises(hc.LibraryError, match=rf"manifest\.json: .*{why}.*make build"):
        load(libdir)


@pytest.mark.parametrize("change", [
    lambda m: m.pop("options"), lambda m: m.update(options=[2, 1]),
    lambda m: m.update(options={"ladrc_order": "2", "sim_chunk": 1}),
    lambda m: m.update(options={"ladrc_order": 99, "sim_chunk": 1}),
    lambda m: m.pop("build_id"), lambda m: m.update(param_names=None),
    lambda m: m.update(generated={"../../etc/passwd": "0"}), lambda m: m.pop("sources"),
    lambda m: m.update(manifest_version=True),
])
def test_wrong_manifest_is_a_library_error(libdir, change):
    m = json.loads((libdir / "manifest.json").read_text())
    change(m)
    (libdir / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(hc.LibraryError, match=r"manifest\.json: .*make build"):
        hc.load_compiled(libdir)


def test_edited_generated_header_is_refused(libdir):
    with open(libdir / "hssv_config.h", "a") as f:
        f.write("/* edited */\n")
    with pytest.raises(hc.LibraryError, match=r"hssv_config\.h: a generated file does not match"):
        hc.load_compiled(libdir)


@pytest.mark.parametrize("source", ["sim_driver.c", "batch_driver.c", "scalar_loop.h"])
def test_changed_driver_source_is_detected(libdir, tmp_path, source):
    # a copy of the source tree's codegen/ with one driver edited after the build
    root = tmp_path / "checkout"
    shutil.copytree(artifacts_root() / "codegen", root / "codegen")
    manifest = json.loads((libdir / "manifest.json").read_text())
    artifacts.check_inputs(libdir, manifest, root)       # unchanged: accepted
    with open(root / "codegen" / source, "a") as f:
        f.write("/* edited after the build */\n")
    with pytest.raises(hc.LibraryError, match=rf"codegen/{source}: changed since the "
                                              rf"libraries .* were built.*make build"):
        artifacts.check_inputs(libdir, manifest, root)


def artifacts_root():
    return repository_root()


def test_stale_build_record_is_refused(libdir):
    rec = libdir / (codegen_info.LIB_NAME + codegen_info.BUILD_RECORD_SUFFIX)
    r = json.loads(rec.read_text())
    r["build_id"] = "f" * 64
    rec.write_text(json.dumps(r))
    with pytest.raises(hc.LibraryError, match=r"libhssv\.so: stale library: built from ffff"):
        hc.load_compiled(libdir)


def test_other_compiler_flags_are_refused(libdir):
    rec = libdir / (codegen_info.LIB_NAME + codegen_info.BUILD_RECORD_SUFFIX)
    r = json.loads(rec.read_text())
    r["cflags"]["gen"] += " -ffast-math"
    rec.write_text(json.dumps(r))
    with pytest.raises(hc.LibraryError, match=r"compiled with other flags"):
        hc.load_compiled(libdir)


@pytest.mark.parametrize("damage", ["truncate", "flip"])
def test_damaged_mpc_library_is_refused(libdir, damage):
    from hssv_casadi.control.mpc.mpc_compiled import LIB_NAME, load_mpc_functions

    lib = libdir / LIB_NAME
    data = bytearray(lib.read_bytes())
    if damage == "truncate":
        data = data[: len(data) // 3]
    else:
        data[len(data) // 2] ^= 0x10
    lib.write_bytes(bytes(data))
    with pytest.raises(hc.LibraryError, match=rf"{LIB_NAME}: corrupted.*make build"):
        load_mpc_functions(libdir)
