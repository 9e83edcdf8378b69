"""`make build`: record a freshly linked library's SHA-256, size and build id beside it.

    python codegen/record_build.py LIB.tmp NAME [MANIFEST:]ID_KEY KIND=FLAGS...

writes ``generated/NAME.build.json`` (atomically) for the library linked as ``LIB.tmp``
(``make`` moves it to NAME afterwards). The loader (hssv_casadi.runtime) hashes the library
file and compares it with this record BEFORE it opens the library, so a truncated or
corrupted file is refused with a LibraryError instead of being mapped (a truncated shared
object kills the process with SIGBUS inside dlopen).
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import tempfile
from pathlib import Path


def main(argv: list[str]) -> int:
    lib_tmp, name, id_key = Path(argv[0]), argv[1], argv[2]
    manifest_name = "manifest.json"
    if ":" in id_key:  # another manifest (the MPC's: mpc_manifest.json:build_id)
        manifest_name, id_key = id_key.split(":", 1)
    cflags = dict(kv.split("=", 1) for kv in argv[3:])
    out_dir = lib_tmp.parent
    manifest = json.loads((out_dir / manifest_name).read_text())
    data = lib_tmp.read_bytes()
    record = {"library": name, "sha256": hashlib.sha256(data).hexdigest(), "size": len(data),
              "build_id": manifest[id_key], "cflags": cflags}
    target = out_dir / (name + ".build.json")
    fd, tmp = tempfile.mkstemp(dir=out_dir, prefix=target.name, suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        json.dump(record, f, indent=1, sort_keys=True)
        f.write("\n")
    os.chmod(tmp, 0o644)
    os.replace(tmp, target)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
