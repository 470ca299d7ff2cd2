"""What the analysis commands write: ``--out DIR`` for a command that writes several files,
``--out FILE`` for one that writes one, refused before any work when it is the other kind; and
the classes in their one spelling (``periodic-n``, ``quasi-periodic``, ``chaotic``,
``transient``, ``unbounded``) in every CSV, NPZ and legend of a bifurcation sweep."""

from __future__ import annotations

import csv
import re

import numpy as np
import pytest
from rotor_monitor.cli.main import build_parser, main
from rotor_monitor.motion.series import make_series
from rotor_monitor.sweeps import figures
from rotor_monitor.sweeps.reference_labels import decide
from rotor_monitor.sweeps.window_classes import series_classes

ONE_SPELLING = re.compile(r"^(periodic-[1-9][0-9]*|quasi-periodic|chaotic|transient|unbounded)$")
#: --out of every command that has one: DIR when it writes several files, FILE when one
OUT = {("run",): "DIR", ("bifurcation",): "DIR", ("bag", "recover"): "DIR", ("orbit",): "FILE",
       ("to-rerun",): "FILE", ("waterfall",): "DIR", ("map",): "DIR"}


def out_flags(parser, path=()):
    """{command path: the --out action} over every command and sub-command."""
    found = {}
    for a in parser._actions:
        if "--out" in a.option_strings:
            found[path] = a
        if a.__class__.__name__ == "_SubParsersAction":
            for name, sub in a.choices.items():
                found.update(out_flags(sub, path + (name,)))
    return found


def test_out_is_a_directory_exactly_for_the_commands_that_write_several_files():
    flags = out_flags(build_parser())
    assert {k: flags[k].metavar for k in OUT if k in flags} == OUT
    for path, a in flags.items():
        assert a.metavar in ("DIR", "FILE"), path
        if a.metavar == "DIR":
            assert "director" in a.help, path


def test_orbit_refuses_a_directory_and_bifurcation_a_file_before_any_work(tmp_path, capsys):
    assert main(["orbit", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rotor-twin: error: --out") and "is a directory" in err and err.count("\n") == 1
    f = tmp_path / "file"
    f.write_text("")
    assert main(["bifurcation", "--param", "f", "--range", "0", "1", "--points", "2", "--out", str(f)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rotor-twin: error: --out") and "is a file" in err and err.count("\n") == 1


def test_a_transient_window_is_called_transient():
    om, t_rev = 410.0, 2 * np.pi / 410.0
    t = np.arange(int(400 * t_rev * 1000)) / 1000.0
    z = 1e-4 * np.exp(-t / (300 * t_rev)) * np.exp(1j * om * t)  # a slow decay: never settles in a window
    s = make_series(t, z.real, z.imag, phase=om * t)
    names, verdict = series_classes(s, 128)
    assert verdict == "transient" and set(names) == {"transient"}


def test_the_reference_labels_and_the_figure_speak_the_same_classes():
    assert decide(0, False, -0.02, True, 1.1, 5000) == "transient"  # a stable orbit still converging
    assert figures.class_key("transient") == "transient"
    assert figures.CLASS_COLOURS["transient"] == "#7f7f7f"  # the grey the diagram always drew it in
    assert figures.class_key("periodic-7") == "periodic-n"
    assert "unresolved" not in figures.CLASS_COLOURS
    with pytest.raises(ValueError, match="unresolved"):
        figures.class_key("unresolved")


def test_bifurcation_outputs_use_the_one_spelling(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["bifurcation", "--preset", "pd_tuned", "--param", "Omega", "--range", "0.9", "1.1",
                 "--points", "2", "--sweep", "up", "--transient", "0", "--record", "20", "--dense", "0",
                 "--keep", "5", "--classes", "window", "--out", str(out), "--name", "b"]) == 0
    text = capsys.readouterr()
    assert text.err == ""  # no bar: stderr is not a terminal
    assert sorted(p.name for p in out.iterdir()) == ["b-window-classes.csv", "b.csv", "b.npz", "b.png"]
    with open(out / "b.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2 and all(ONE_SPELLING.match(r["label"]) for r in rows), rows
    lines = (out / "b-window-classes.csv").read_text().splitlines()
    assert lines[0] == "# up"
    window = [n for line in lines[1:] for n in line.split(",")]
    assert len(window) == 2 and all(ONE_SPELLING.match(n) for n in window), window
    d = np.load(out / "b.npz")
    assert all(ONE_SPELLING.match(str(n)) for n in d["label_name"].ravel())
    assert "unresolved" not in text.out


def test_the_bifurcation_figure_has_the_lyapunov_panel_under_the_diagram(tmp_path):
    """λ of every bounded point against the parameter, coloured by class, with the zero line; an
    unbounded point (λ nan) is left out."""
    from types import SimpleNamespace

    import matplotlib.pyplot as plt
    from rotor_monitor.sweeps.figures import CLASS_COLOURS, lyapunov_panel

    labs = [SimpleNamespace(lyapunov=v) for v in (-0.2, 0.0005, 0.3, float("nan"))]
    names = np.array([["periodic-1", "quasi-periodic", "chaotic", "unbounded"]])
    res = SimpleNamespace(directions=("up",), values=np.array([1.0, 2.0, 3.0, 4.0]), labels=[labs])
    fig, ax = plt.subplots()
    lyapunov_panel(ax, res, names)
    pts = ax.collections[0]
    assert pts.get_offsets().tolist() == [[1.0, -0.2], [2.0, 0.0005], [3.0, 0.3]]
    from matplotlib.colors import to_rgba

    want = [to_rgba(CLASS_COLOURS[n]) for n in ("periodic-1", "quasi-periodic", "chaotic")]
    assert [tuple(c) for c in pts.get_facecolors()] == want
    assert any(list(line.get_ydata()) == [0.0, 0.0] for line in ax.lines)  # the zero line
    plt.close(fig)
