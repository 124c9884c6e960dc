"""Issue 14: every output is written to a temporary file and renamed (the old file, the new file or
none, never a truncated one), JSON is strict, and the record is written before the bulky files."""

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI

from meshless_plugin.io import atomic_path, atomic_write, write_json_atomic

serial = pytest.mark.skipif(MPI.COMM_WORLD.size > 1, reason="files of one process")


def _strict_loads(text):
    def refuse(token):
        raise ValueError(f"non-strict JSON token {token}")

    return json.loads(text, parse_constant=refuse)


@serial
def test_a_failing_writer_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "r.json"
    target.write_text('{"old": true}\n')
    with pytest.raises(RuntimeError):
        with atomic_write(target) as fh:
            fh.write('{"new": ')
            raise RuntimeError("interrupted")
    assert target.read_text() == '{"old": true}\n'
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(tmp_path / "u.vtu") as tmp:
            tmp.write_bytes(b"<VTKFile")
            raise KeyboardInterrupt
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]


@serial
def test_json_is_strict_and_says_which_values_were_not_finite(tmp_path):
    target = tmp_path / "r.json"
    write_json_atomic(target, {"error": {"l2": float("nan"), "max": np.float64(np.inf)}, "n": np.int64(3),
                               "v": np.array([1.0, -np.inf])})
    rec = _strict_loads(target.read_text())
    assert rec == {"error": {"l2": None, "max": None}, "n": 3, "v": [1.0, None],
                   "non_finite": ["error.l2", "error.max", "v[1]"]}
    write_json_atomic(target, {"ok": 1.5})
    assert "non_finite" not in _strict_loads(target.read_text())


@serial
def test_vtu_writer_failing_midway_keeps_the_old_file(tmp_path, monkeypatch):
    import meshio

    from meshless_plugin.cloud import create_box_cloud
    from meshless_plugin.io.fields import write_particles_vtu

    c = create_box_cloud([[0, 1], [0, 1]], [5, 5], comm=MPI.COMM_SELF)
    target = tmp_path / "u.vtu"
    write_particles_vtu(str(target), c, {"u": np.arange(25.0)})
    good = target.read_bytes()
    assert meshio.read(target).point_data["u"].tolist() == list(range(25))

    def broken(path, mesh, file_format=None):
        Path(path).write_bytes(good[:338])  # a truncated file, as the issue found after a SIGINT
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(meshio, "write", broken)
    with pytest.raises(ValueError, match=r"\[output\] vtu = .*u.vtu'.*No space left on device"):
        write_particles_vtu(str(target), c, {"u": np.zeros(25)})
    assert target.read_bytes() == good and sorted(p.name for p in tmp_path.iterdir()) == ["u.vtu"]


def test_the_record_is_written_before_the_bulky_files(tmp_path_factory, monkeypatch, capsys):
    import meshless_plugin.io.fields as fields
    from meshless_plugin.cli.main import main
    from meshless_plugin.io import write_scene_toml

    comm = MPI.COMM_WORLD
    folder = Path(comm.bcast(str(tmp_path_factory.mktemp("order")) if comm.rank == 0 else None))
    scene = {"name": "o", "domain": {"box": [[0.0, 1.0], [0.0, 1.0]]}, "particles": {"n": [7, 7]},
             "exact": {"solution": "1 + x"}, "output": {"vtu": str(folder / "u.vtu")}}
    if comm.rank == 0:
        write_scene_toml(folder / "s.toml", scene)
    comm.Barrier()
    seen = []

    def spy(path, cloud, data):
        seen.append((folder / "r.json").exists())
        raise OSError("disk gone")  # an error inside the writer that is not a bad path: a bug

    monkeypatch.setattr(fields, "write_particles_vtu", spy)
    code = main(["run", str(folder / "s.toml"), "--json", str(folder / "r.json"), "--quiet"])
    capsys.readouterr()
    comm.Barrier()
    # rank 0 writes the record; it exists there before any bulky file is started
    assert len(seen) == 1 and (seen[0] or comm.rank > 0) and code == 2  # an OSError: refused with its text
    assert _strict_loads((folder / "r.json").read_text())["status"] == "ok"


WRITER = """
import sys
import numpy as np
from meshless_plugin.io import write_json_atomic
i = 0
big = {"values": np.linspace(0, 1, 100000), "tag": None}
while True:
    big["tag"] = i
    write_json_atomic(sys.argv[1], big)
    i += 1
"""


@serial
def test_kills_at_random_times_leave_no_truncated_file(tmp_path):
    """SIGKILL (harsher than SIGINT: no handler runs) at random times during a loop of 2 MB JSON writes:
    the file is always absent or complete."""
    rng = random.Random(14)
    target = tmp_path / "r.json"
    script = tmp_path / "w.py"
    script.write_text(WRITER)
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    tags = []
    for _ in range(8):
        proc = subprocess.Popen([sys.executable, str(script), str(target)], env=env)
        time.sleep(rng.uniform(0.8, 1.6))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        if target.exists():
            rec = _strict_loads(target.read_text())
            assert len(rec["values"]) == 100000
            tags.append(rec["tag"])
    assert tags, "no write finished: the sleeps are too short for this machine"
