"""A real PostgreSQL server for the ablations tests.

It runs on a fresh data directory with trust authentication on 127.0.0.1 and a free port, as the
`postgres` user when the tests run as root (PostgreSQL refuses to run as root), and is stopped at
the end of the session.
"""
import glob
import os
import pwd
import shutil
import socket
import subprocess
import tempfile
from pathlib import Path

import pytest


def _pg_binary(name: str) -> str:
    found = shutil.which(name) or next(iter(sorted(glob.glob(f"/usr/lib/postgresql/*/bin/{name}"))), None)
    if found is None:
        raise RuntimeError(f"PostgreSQL's {name} is neither on PATH nor under /usr/lib/postgresql/*/bin "
                           "(.ci/run installs the Debian package)")
    return found


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="session")
def postgres_url():
    as_root = os.geteuid() == 0
    user = ["runuser", "-u", "postgres", "--"] if as_root else []
    home = Path(tempfile.mkdtemp(prefix="ablations-pg-"))
    if as_root:
        entry = pwd.getpwnam("postgres")
        os.chown(home, entry.pw_uid, entry.pw_gid)
    data, port = home / "data", _free_port()
    subprocess.run([*user, _pg_binary("initdb"), "-D", str(data), "-A", "trust", "-U", "postgres"], check=True,
                   capture_output=True)
    pg_ctl = _pg_binary("pg_ctl")
    subprocess.run([*user, pg_ctl, "-D", str(data), "-l", str(home / "log"), "-w", "-o",
                    f"-p {port} -k {home} -c listen_addresses=127.0.0.1", "start"], check=True, capture_output=True)
    try:
        yield f"postgresql://postgres@127.0.0.1:{port}/postgres"
    finally:
        subprocess.run([*user, pg_ctl, "-D", str(data), "-w", "-m", "immediate", "stop"], capture_output=True)
        shutil.rmtree(home, ignore_errors=True)


