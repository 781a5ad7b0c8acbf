"""study.io.OutputFolder, the one mechanism behind every ``--out`` (issue 18 items 12-14, issue 17 item 6, issue 16
item 4): written as a whole, nothing left beside it, only its own files replaced, concurrent runs never mixed, a
signal a library swallows still discards the run; and read_json refuses duplicate keys (issue 18 item 10)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from study.errors import InputError
from study.io import MANIFEST, OutputFolder, read_json


def _write(folder: OutputFolder, files: dict[str, str]) -> Path:
    with folder as tmp:
        for name, text in files.items():
            (tmp / name).parent.mkdir(parents=True, exist_ok=True)
            (tmp / name).write_text(text)
    return folder.target


def test_a_rerun_replaces_the_old_set_exactly(tmp_path):
    out = tmp_path / "o"
    _write(OutputFolder(out, "test"), {"a.txt": "1", "b.txt": "2", "sub/c.txt": "3"})
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*")) == [MANIFEST, "a.txt", "b.txt", "sub",
                                                                            "sub/c.txt"]
    manifest = json.loads((out / MANIFEST).read_text())["files"]
    assert set(manifest) == {"a.txt", "b.txt", "sub/c.txt"} and manifest["a.txt"]["bytes"] == 1
    _write(OutputFolder(out, "test"), {"a.txt": "new"})
    assert sorted(os.listdir(out)) == [MANIFEST, "a.txt"] and (out / "a.txt").read_text() == "new"
    assert sorted(os.listdir(tmp_path)) == ["o"]  # no temporary or old folder beside it


def test_an_existing_empty_folder_is_used(tmp_path):
    (tmp_path / "o").mkdir()
    _write(OutputFolder(tmp_path / "o", "test"), {"a.txt": "1"})
    assert sorted(os.listdir(tmp_path / "o")) == [MANIFEST, "a.txt"]


@pytest.mark.parametrize("case", ["foreign file", "changed file", "no manifest", "damaged manifest", "extra folder"])
def test_a_folder_holding_what_study_did_not_write_is_refused_and_kept(tmp_path, case):
    out = tmp_path / "o"
    if case == "no manifest":
        out.mkdir()
        (out / "view_000.png").write_text("the user's own picture")  # named like an output, but not ours
    else:
        _write(OutputFolder(out, "test"), {"view_000.png": "ours"})
        if case == "foreign file":
            (out / "notes.txt").write_text("mine")
        elif case == "changed file":
            (out / "view_000.png").write_text("edited by the user")
        elif case == "damaged manifest":
            (out / MANIFEST).write_text("{")
        else:
            (out / "keep").mkdir()
    before = {p.relative_to(out).as_posix(): (p.read_bytes() if p.is_file() else None) for p in out.rglob("*")}
    with pytest.raises(InputError) as e:
        OutputFolder(out, "test")
    msg = str(e.value)
    assert msg.startswith("--out ") and "\n" not in msg and ("not written by study" in msg or "changed" in msg
                                                             or "damaged" in msg), msg
    assert {p.relative_to(out).as_posix(): (p.read_bytes() if p.is_file() else None) for p in out.rglob("*")} == before


def test_foreign_content_appearing_during_the_run_is_refused_at_the_rename(tmp_path):
    out = tmp_path / "o"
    folder = OutputFolder(out, "test")
    with pytest.raises(InputError, match="not written by study"):
        with folder as tmp:
            (tmp / "a.txt").write_text("1")
            out.mkdir()
            (out / "theirs.txt").write_text("x")  # another program wrote here meanwhile
    assert sorted(os.listdir(out)) == ["theirs.txt"] and sorted(os.listdir(tmp_path)) == ["o"]


def test_a_symlink_to_a_folder_is_followed_and_kept(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "link").symlink_to("real")
    _write(OutputFolder(tmp_path / "link", "test"), {"a.txt": "1"})
    _write(OutputFolder(tmp_path / "link", "test"), {"b.txt": "2"})  # a rerun through the link
    assert (tmp_path / "link").is_symlink() and os.readlink(tmp_path / "link") == "real"
    assert sorted(os.listdir(real)) == [MANIFEST, "b.txt"] and sorted(os.listdir(tmp_path)) == ["link", "real"]
    (tmp_path / "dangling").symlink_to("nowhere")
    with pytest.raises(InputError, match="symbolic link to a missing folder"):
        OutputFolder(tmp_path / "dangling", "test")


def test_the_current_folder_and_its_ancestors_are_refused(tmp_path, monkeypatch):
    work = tmp_path / "w"
    work.mkdir()
    monkeypatch.chdir(work)
    for given in (".", "..", str(work), "./"):
        with pytest.raises(InputError, match="is the current folder or holds it"):
            OutputFolder(given, "test")
    with pytest.raises(InputError, match="root folder"):
        OutputFolder("/", "test")
    with pytest.raises(InputError, match="empty string"):
        OutputFolder("  ", "test")
    assert os.listdir(work) == []


def test_a_failed_run_leaves_nothing_not_even_the_parents_it_made(tmp_path):
    folder = OutputFolder(tmp_path / "a" / "b" / "o", "test")
    with pytest.raises(RuntimeError):
        with folder as tmp:
            (tmp / "x.txt").write_text("half")
            raise RuntimeError("a crash in the middle")
    assert os.listdir(tmp_path) == []


_SWALLOW = r"""
import os, signal, sys
from pathlib import Path
from study import signals
from study.io import OutputFolder
signals.install()
out, sig = Path(sys.argv[1]), signal.Signals[sys.argv[2]]
folder = OutputFolder(out, "test")
try:
    with folder as tmp:
        (tmp / "x.txt").write_text("1")
        try:  # a library swallowing Ctrl-C (or the SIGTERM exception)
            os.kill(os.getpid(), sig)
            while not signals.received():  # wait for the state: the handler has run
                pass
        except KeyboardInterrupt:
            pass
        (tmp / "y.txt").write_text("2")  # ... and the work goes on to the end
    print("committed")
except KeyboardInterrupt as exc:
    print(type(exc).__name__, signals.received() == sig)
"""


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_a_signal_a_library_swallows_still_discards_the_run(tmp_path, sig):
    """The cause of the old SIGINT race: the KeyboardInterrupt may land in a library that catches it and goes on;
    the folder must then not be renamed into place. (In a child process: the signal goes to that process.)"""
    p = subprocess.run([sys.executable, "-c", _SWALLOW, str(tmp_path / "o"), sig], capture_output=True, text=True,
                       timeout=300)
    want = "KeyboardInterrupt True" if sig == "SIGINT" else "Terminated True"
    assert (p.returncode, p.stdout.strip(), p.stderr) == (0, want, "")
    assert os.listdir(tmp_path) == []


_LATE = r"""
import os, signal, sys
from pathlib import Path
from study import signals
from study.io import OutputFolder
signals.install()
with OutputFolder(Path(sys.argv[1]), "test") as tmp:
    (tmp / "a.txt").write_text("1")
assert signals.committed()
os.kill(os.getpid(), signal.SIGTERM)  # ignored: the run's work is in place
while not signals.received():
    pass
print("done", signals.received() == signal.SIGTERM)
"""


def test_after_the_rename_a_signal_is_too_late_to_matter(tmp_path):
    p = subprocess.run([sys.executable, "-c", _LATE, str(tmp_path / "o")], capture_output=True, text=True, timeout=300)
    assert (p.returncode, p.stdout.strip(), p.stderr) == (0, "done True", "")
    assert sorted(os.listdir(tmp_path / "o")) == [MANIFEST, "a.txt"]


_WRITER = r"""
import sys, time
from pathlib import Path
from study.io import OutputFolder
me, out, start = sys.argv[1], sys.argv[2], Path(sys.argv[3])
folder = OutputFolder(out, "test")
while not start.exists():  # every writer is past its checks before any writes
    time.sleep(0.001)
with folder as tmp:
    for i in range(40):
        (tmp / f"f{i:02d}.txt").write_text(me)
"""


def test_concurrent_processes_never_mix_their_files(tmp_path):
    out, start = tmp_path / "o", tmp_path / "go"
    procs = [subprocess.Popen([sys.executable, "-c", _WRITER, str(k), str(out), str(start)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for k in range(4)]
    start.touch()
    results = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), results
    owners = {(out / f"f{i:02d}.txt").read_text() for i in range(40)}
    assert len(owners) == 1, owners  # one complete set, from one writer
    assert sorted(os.listdir(out)) == sorted([MANIFEST] + [f"f{i:02d}.txt" for i in range(40)])
    assert sorted(os.listdir(tmp_path)) == ["go", "o"]
    OutputFolder(out, "test")  # and the winner's manifest is intact: the folder may be replaced again


@pytest.mark.parametrize("text, key", [('{"views": [1], "views": [2]}', "views"),
                                       ('{"a": {"kx": 1, "kx": 2}}', "kx"),
                                       ('[{"R": 1}, {"t": 1, "t": 1}]', "t")])
def test_duplicate_json_keys_are_refused(tmp_path, text, key):
    p = tmp_path / "in.json"
    p.write_text(text)
    with pytest.raises(InputError) as e:
        read_json(p)
    assert str(e.value) == f"{p}: duplicate key {key!r} in a JSON object (each key may appear once)"
    p.write_text('{"a": {"kx": 1}, "b": {"kx": 2}}')  # the same key in two objects is fine
    assert read_json(p) == {"a": {"kx": 1}, "b": {"kx": 2}}
