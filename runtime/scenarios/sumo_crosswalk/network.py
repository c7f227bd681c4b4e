"""The crosswalk network: plain-XML sources in `network/`, built with SUMO's `netconvert` at first use.

The build (`crosswalk.net.xml`) is cached, never committed, under
`$NUMERLA_CACHE/sumo/<key>/` (default `~/.cache/numerla`), where the key hashes the sources, the
netconvert options and the SUMO version: editing a source or upgrading SUMO rebuilds it, nothing
else does. The build is written to a temporary file in the same folder and renamed into place, so
a parallel worker or an interrupted build never sees half a network.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import tempfile
from pathlib import Path

SOURCES_DIR = Path(__file__).resolve().parent / "network"
NODES, EDGES, CONNECTIONS, PROGRAMS = (
    SOURCES_DIR / f"crosswalk.{kind}.xml" for kind in ("nod", "edg", "con", "tll")
)
ADDITIONAL = SOURCES_DIR / "crosswalk.add.xml"  # vehicle / pedestrian types and the car's route
NETCONVERT_OPTIONS = (
    "--no-turnarounds", "true",
    "--offset.disable-normalization", "true",  # keep the sources' coordinates (the env's geometry)
    "--no-warnings", "true",
)  # fmt: skip


class NetworkBuildError(RuntimeError):
    """netconvert failed; the message holds its output."""


def sumo_version() -> str:
    import libsumo

    return str(libsumo.getVersion()[1])


def cache_root() -> Path:
    return Path(os.environ.get("NUMERLA_CACHE", Path.home() / ".cache" / "numerla")) / "sumo"


def build_key() -> str:
    digest = hashlib.sha256()
    for source in (NODES, EDGES, CONNECTIONS, PROGRAMS):
        digest.update(source.name.encode() + b"\0" + source.read_bytes() + b"\0")
    digest.update(" ".join(NETCONVERT_OPTIONS).encode() + b"\0" + sumo_version().encode())
    return digest.hexdigest()[:16]


def network_path() -> Path:
    """The built network, building it first if this key has no build yet."""
    target = cache_root() / build_key() / "crosswalk.net.xml"
    if not target.is_file():
        build(target)
    return target


def build(target: Path) -> Path:
    """Run netconvert on the sources into `target` (atomically)."""
    from sumolib import checkBinary

    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".crosswalk.", suffix=".net.xml", dir=target.parent)
    os.close(fd)
    cmd = [
        checkBinary("netconvert"),
        "--node-files", str(NODES), "--edge-files", str(EDGES),
        "--connection-files", str(CONNECTIONS), "--tllogic-files", str(PROGRAMS),
        *NETCONVERT_OPTIONS, "--output-file", tmp,
    ]  # fmt: skip
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if done.returncode != 0:
            raise NetworkBuildError(f"netconvert failed ({done.returncode}):\n{done.stdout}{done.stderr}")
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return target
