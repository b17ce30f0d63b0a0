"""The last bad inputs (issue 20 §4): every case of the probe that ended in a traceback, a
hang, lost or replaced files, or a silently wrong run, with what it must do instead.

The CLI cases are one table, :data:`CLI_CASES`: rows of (argv, expected exit status, a
fragment of the one line printed on stderr), run through :func:`cli_run.run`. Paths in an
argv use ``{tmp}`` (the test's own folder, holding the bad URDFs of :func:`_bad_urdfs`).
The cases that need more than one line of stderr checked (files left as they were,
processes ended, API errors) follow the table.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

import numpy as np
import pytest

import balance_pin as bp
from balance_pin.io import STAGING_PREFIX, atomic_write, check_output_path, staged_dir
from cli_run import run as cli_run

ROOT = Path(__file__).resolve().parents[1]
BODY = (ROOT / "urdf" / "sagittal-2link.urdf").read_text()
#: The hip joint's origin and the ankle joint's origin in sagittal-2link.urdf (edited below).
HIP_ORIGIN = 'xyz="0.0 0.0 0.8592500000000001" rpy="0.0 -0.0 0.0"'
ANKLE_ORIGIN = 'xyz="0.0 0.0 0.06825" rpy="0.0 -0.0 0.0"'
HAT_BOX = '<box size="0.16 0.21 0.504"/>'


def _edit(old, new, count=1):
    assert BODY.count(old) == count, old
    return BODY.replace(old, new)


def _mesh(filename):
    return _edit(HAT_BOX, f'<mesh filename="{filename}"/>')


#: name → URDF text of each bad body (written into the test's folder).
BAD_URDFS = {
    "http-mesh": _mesh("http://example.com/hat.stl"),
    "absolute-mesh": _mesh("/etc/passwd"),
    "up-mesh": _mesh("../../../etc/passwd"),
    "file-mesh": _mesh("file:///etc/shadow"),
    "package-unknown": _mesh("package://no_such_package/meshes/hat.stl"),
    "axis-zero": _edit('<axis xyz="0.0 1.0 0.0"/>', '<axis xyz="0 0 0"/>', 2),
    "huge-link": _edit(HIP_ORIGIN, 'xyz="0.0 0.0 1e6" rpy="0.0 -0.0 0.0"'),
    "leaning": _edit(HIP_ORIGIN, 'xyz="0.0 0.0 0.8592500000000001" rpy="0.0 0.3 0.0"'),
    "hanging": _edit(ANKLE_ORIGIN, 'xyz="0.0 0.0 0.06825" rpy="0.0 3.141592653589793 0.0"'),
    "entity": _edit("<?xml version='1.0' encoding='ASCII'?>",
                    "<?xml version='1.0' encoding='ASCII'?>\n<!DOCTYPE robot [<!ENTITY m \"20.5\">]>").replace(
        '<mass value="20.509999999999998"/>', '<mass value="&m;"/>'),
    "nan-origin": _edit(HIP_ORIGIN, 'xyz="0.0 0.0 nan" rpy="0.0 -0.0 0.0"'),
}


@pytest.fixture
def bad(tmp_path):
    """The test's folder with every URDF of :data:`BAD_URDFS` and a FIFO named 'fifo'."""
    for name, text in BAD_URDFS.items():
        (tmp_path / f"{name}.urdf").write_text(text)
    os.mkfifo(tmp_path / "fifo")
    return tmp_path


VIEW = ["view", "--no-browser", "--force", "--html", "{tmp}/page.html", "--urdf"]
LIN = ["linearize", "--urdf"]
SWEEP = ["sweep", "--vary", "theta1=0.05", "--t-final", "0.1", "--no-progress", "--connect-timeout", "0.5",
         "--scheduler"]

#: (argv, exit status, fragment of the one line on stderr).
CLI_CASES = [
    # mesh paths: resolved inside the URDF's folder, other schemes and places refused before opening
    (VIEW + ["{tmp}/http-mesh.urdf"], 2, "mesh 'http://example.com/hat.stl'"),
    (VIEW + ["{tmp}/absolute-mesh.urdf"], 2, "outside the URDF's folder"),
    (VIEW + ["{tmp}/up-mesh.urdf"], 2, "outside the URDF's folder"),
    (VIEW + ["{tmp}/file-mesh.urdf"], 2, "mesh 'file:///etc/shadow'"),
    (VIEW + ["{tmp}/package-unknown.urdf"], 2, "package 'no_such_package' is not known"),
    (["view", "--model", "thesis-case2", "--no-browser", "--host", "8.8.8.8"], 2,
     "host '8.8.8.8' is not an address of this machine"),
    (["view", "--model", "thesis-case2", "--no-browser", "--host", "169.254.77.1"], 2, "(link-local) is not an address"),
    (["view", "--model", "thesis-case2", "--no-browser", "--host", "fe80::1"], 2, "(link-local) is not an address"),
    (["view", "--model", "thesis-case2", "--html", "{tmp}/page.html", "--host", "127.0.0.1"], 2,
     "--host set the live viewer; --html writes a page"),
    (["view", "--model", "thesis-case2", "--html", "{tmp}/page.html", "--seconds", "3"], 2,
     "--seconds set the live viewer"),
    (LIN + ["{tmp}/file-mesh.urdf"], 2, "file:///etc/shadow"),
    # bodies that are not what balance-pin models
    (LIN + ["{tmp}/axis-zero.urdf"], 2, "axis xyz='0 0 0' has zero length"),
    (LIN + ["{tmp}/huge-link.urdf"], 2, "1e+06 m away; at most 100 m"),
    (LIN + ["{tmp}/leaning.urdf"], 2, "not upright at q = 0"),
    (LIN + ["{tmp}/hanging.urdf"], 2, "below it (a hanging chain)"),
    (LIN + ["{tmp}/entity.urdf"], 2, "<!DOCTYPE> (entity declarations) is not accepted"),
    (LIN + ["{tmp}/nan-origin.urdf"], 2, "xyz='0.0 0.0 nan' must be three finite numbers"),
    # files that are not URDF files: refused by type, never read (no hang, no MemoryError)
    (LIN + ["/dev/zero"], 2, "not a regular file"),
    (LIN + ["/dev/urandom"], 2, "not a regular file"),
    (LIN + ["{tmp}/fifo"], 2, "not a regular file"),
    (LIN + ["{tmp}"], 2, "it is a folder"),
    # scheduler addresses distributed cannot use
    (SWEEP + ["tcp://"], 2, "scheduler address 'tcp://'"),
    (SWEEP + ["tcp://127.0.0.1:abc"], 2, "port"),
    (SWEEP + ["bogus://x"], 2, "'bogus'"),
    (SWEEP + ["tls://127.0.0.1:8786"], 2, "tls"),
    (SWEEP + ["inproc://x"], 2, "inproc"),
    (SWEEP + ["ucx://127.0.0.1:8786"], 2, "ucx"),
    # outputs that are not regular files: refused, never replaced
    (["simulate", "--model", "thesis-case2", "--t-final", "0.1", "--csv", "{tmp}/fifo", "--force"], 2,
     "is a FIFO (named pipe), not a regular file"),
    (["urdf", "-o", "{tmp}/fifo", "--force"], 2, "not a regular file"),
    (["reproduce", "--quick", "--out", ""], 2, "needs a folder name"),
]


@pytest.mark.parametrize("argv, code, fragment", CLI_CASES, ids=[" ".join(c[0])[:60] for c in CLI_CASES])
def test_bad_input_is_one_line(argv, code, fragment, bad, capsys, monkeypatch):
    monkeypatch.chdir(bad)
    argv = [a.replace("{tmp}", str(bad)) for a in argv]
    got, out, err = cli_run(argv, capsys)
    lines = err.strip().splitlines()
    assert got == code, err
    assert len(lines) == 1 and lines[0].startswith("balance-pin"), err
    assert fragment in lines[0], lines[0]
    assert stat.S_ISFIFO(os.stat(bad / "fifo").st_mode)  # the FIFO is still a FIFO
    assert not (bad / "page.html").exists()


# -- meshes: the accepted ones, resolved inside the URDF's folder or its package ------------------
_STL = "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 0.1 0 0\nvertex 0 0.1 0\nendloop\nendfacet\nendsolid t\n"


def test_meshes_inside_the_urdf_folder_or_its_package_are_drawn(tmp_path, capsys):
    """mybot/urdf/a.urdf names meshes/hat.stl (relative), package://mybot/meshes/hat.stl (the
    package is the URDF's ancestor folder 'mybot') and an absolute path inside its folder: all
    three load with the mesh as an absolute path and the page is written; a missing mesh, and
    an unreadable one, is one line."""
    from balance_pin.body.validation import URDFError, resolve_meshes

    pkg = tmp_path / "mybot"
    (pkg / "urdf" / "meshes").mkdir(parents=True)
    (pkg / "meshes").mkdir()
    for folder in (pkg / "urdf" / "meshes", pkg / "meshes"):
        (folder / "hat.stl").write_text(_STL)
    urdf = pkg / "urdf" / "a.urdf"
    for name, expected in (("meshes/hat.stl", pkg / "urdf" / "meshes" / "hat.stl"),
                           ("package://mybot/meshes/hat.stl", pkg / "meshes" / "hat.stl"),
                           (str(pkg / "urdf" / "meshes" / "hat.stl"), pkg / "urdf" / "meshes" / "hat.stl")):
        urdf.write_text(_mesh(name))
        model = bp.load_urdf(urdf)
        assert f'filename="{expected}"' in model.urdf
        page = tmp_path / "page.html"
        code, out, err = cli_run(["view", "--urdf", str(urdf), "--html", str(page), "--force", "--no-browser"], capsys)
        assert code == 0 and page.stat().st_size > 1000, err
    # a package given explicitly, and one on ROS_PACKAGE_PATH
    assert str(pkg / "meshes" / "hat.stl") in resolve_meshes(_mesh("package://other/hat.stl"), urdf,
                                                              packages={"other": pkg / "meshes"})
    with pytest.raises(URDFError, match="outside package 'other'"):
        resolve_meshes(_mesh("package://other/../../x.stl"), urdf, packages={"other": pkg / "meshes"})
    # a symbolic link inside the folder that leads outside it is outside
    (pkg / "urdf" / "meshes" / "out.stl").symlink_to("/etc/passwd")
    with pytest.raises(URDFError, match="outside the URDF's folder"):
        resolve_meshes(_mesh("meshes/out.stl"), urdf)
    for name, fragment in (("meshes/nope.stl", "is not a file"), ("meshes/bad.stl", "cannot read its visuals")):
        (pkg / "urdf" / "meshes" / "bad.stl").write_text("not a mesh")
        urdf.write_text(_mesh(name))
        code, out, err = cli_run(["view", "--urdf", str(urdf), "--html", str(tmp_path / "p2.html"), "--no-browser"],
                                 capsys)
        assert code == 2 and len(err.strip().splitlines()) == 1 and fragment in err, err


def test_file_scheme_mesh_is_never_opened(tmp_path, monkeypatch):
    """file:///etc/shadow is refused by name: no open() of it happens while loading."""
    import builtins

    opened = []
    real_open = builtins.open

    def spy(file, *a, **k):
        opened.append(str(file))
        return real_open(file, *a, **k)

    urdf = tmp_path / "a.urdf"
    urdf.write_text(BAD_URDFS["file-mesh"])
    monkeypatch.setattr(builtins, "open", spy)
    with pytest.raises(bp.errors.BalancePinError, match="file:///etc/shadow"):
        bp.load_urdf(urdf)
    monkeypatch.undo()
    assert opened == [str(urdf)] and not any("shadow" in o for o in opened)


# -- outputs that are not regular files: refused, never replaced --------------------------------
def test_fifo_and_device_outputs_are_refused_not_replaced(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for force in (False, True):
        with pytest.raises(bp.errors.BalancePinError, match="FIFO"):
            check_output_path(fifo, force=force)
        with pytest.raises(bp.errors.BalancePinError, match="FIFO"):
            atomic_write(fifo, lambda f: f.write("x"), force=force)
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fifo"]  # no temporary file left
    # /dev/null is only stat'ed (check_output_path refuses before any file is created)
    with pytest.raises(bp.errors.BalancePinError, match="character device"):
        check_output_path("/dev/null", force=True)
    assert stat.S_ISCHR(os.lstat("/dev/null").st_mode)
    # a symbolic link to a FIFO is a FIFO too
    (tmp_path / "link").symlink_to(fifo)
    with pytest.raises(bp.errors.BalancePinError, match="FIFO"):
        check_output_path(tmp_path / "link", force=True)


# -- a symbolic link as the output folder: written through, the user's files stay --------------
def _files(folder):
    return {str(p.relative_to(folder)): p.read_text() for p in sorted(Path(folder).rglob("*")) if p.is_file()}


@pytest.mark.parametrize("existing", [False, True])
def test_staged_dir_writes_through_a_symlinked_folder(tmp_path, existing):
    """LINK -> mine/ (the user's folder with notes.txt and a report.md of an earlier run): the
    run's files land in mine/, notes.txt stays where it is, LINK stays a link to mine/, and no
    temporary folder or '-old-' link is left."""
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("the user's own file")
    (mine / "figures").mkdir()
    (mine / "figures" / "sketch.png").write_text("the user's figure")
    if existing:
        (mine / "report.md").write_text("an earlier report")
    link = tmp_path / "LINK"
    link.symlink_to(mine, target_is_directory=True)
    with staged_dir(link) as stage:
        (stage / "report.md").write_text("new")
        (stage / "figures").mkdir()
        (stage / "figures" / "a.png").write_text("png")
        assert not stage.is_relative_to(mine)
    assert link.is_symlink() and link.resolve() == mine.resolve()
    assert _files(mine) == {"notes.txt": "the user's own file", "figures/sketch.png": "the user's figure",
                            "report.md": "new", "figures/a.png": "png"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["LINK", "mine"]


def test_staged_dir_never_moves_what_it_did_not_write(tmp_path, monkeypatch):
    """Into a real folder too: the user's entries keep their inode (never moved), and a
    conflict (the run writes a file where the user has a folder) refuses before anything moves."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    (out / "summary.json").mkdir()  # the user's folder where the run writes a file
    inode = os.stat(out / "notes.txt").st_ino
    with pytest.raises(bp.errors.BalancePinError, match="cannot replace a folder with a file"):
        with staged_dir(out) as stage:
            (stage / "report.md").write_text("new")
            (stage / "summary.json").write_text("{}")
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "summary.json"]  # report.md not moved in
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    (out / "summary.json").rmdir()
    with staged_dir(out) as stage:
        (stage / "report.md").write_text("new")
    assert os.stat(out / "notes.txt").st_ino == inode and os.stat(out).st_ino == os.stat(out).st_ino
    assert _files(out) == {"notes.txt": "mine", "report.md": "new"}


def test_reproduce_out_symlink_keeps_the_users_folder(tmp_path, monkeypatch):
    """reproduce(out=LINK), LINK -> the user's folder, with and without force: the report is
    written into that folder, the user's file stays, LINK stays a link and nothing is left
    beside it (the report's computation is replaced by a writer of two files: what is tested
    is the output folder, through reproduce's own staging)."""
    import types

    import balance_pin.report.reproduce as rr

    def run_and_write(stage, *a, **k):
        (stage / "figures").mkdir(exist_ok=True)
        (stage / "report.md").write_text("report")
        (stage / "figures" / "f.png").write_text("png")
        return types.SimpleNamespace()

    monkeypatch.setattr(rr, "_run_and_write", run_and_write)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("the user's own file")
    link = tmp_path / "LINK"
    link.symlink_to(mine)
    for force in (False, True):
        rep = rr.reproduce(link, quick=True, force=force, progress=False)
        assert rep.out_dir == link
        assert _files(mine) == {"notes.txt": "the user's own file", "report.md": "report", "figures/f.png": "png"}
        assert link.is_symlink() and link.resolve() == mine.resolve()
        assert sorted(p.name for p in tmp_path.iterdir()) == ["LINK", "mine"]
        (mine / "report.md").unlink()
