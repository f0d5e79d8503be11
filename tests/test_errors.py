"""The exception tree: located errors print as diagnostics; the CLI prints them once."""

from __future__ import annotations

import pickle

from povballoon import errors
from povballoon.errors import Loc, PovballoonError, RenderError, SolveError, StoryboardError


def test_an_error_without_a_place_is_its_message():
    err = SolveError("Newton did not converge at volume 2 in 60 iterations")
    assert err.loc is None and err.diagnostic() is None
    assert str(err) == "Newton did not converge at volume 2 in 60 iterations"


def test_a_located_error_prints_as_a_diagnostic():
    err = SolveError("the membrane solve failed", loc=Loc("b.yaml", 12, 5), path="balloons[0]")
    assert str(err) == "b.yaml:12:5: balloons[0]: the membrane solve failed"
    assert err.diagnostic() == errors.Diagnostic(Loc("b.yaml", 12, 5), "balloons[0]", err.message)


def test_located_keeps_the_innermost_place():
    err = SolveError("no descent")
    assert err.located(Loc("b.yaml", 3, 7), "timeline[1]") is err
    err.located(Loc("b.yaml", 1, 1), "")                     # an outer raiser's guess loses
    assert str(err) == "b.yaml:3:7: timeline[1]: no descent"


def test_a_storyboard_error_is_its_sorted_diagnostics():
    late = errors.Diagnostic(Loc("s.yaml", 9, 3), "title", "wrong type")
    early = errors.Diagnostic(Loc("s.yaml", 2, 1), "version", "must be 1 (got 2)")
    err = StoryboardError([late, early])
    assert str(err) == "s.yaml:2:1: version: must be 1 (got 2)\ns.yaml:9:3: title: wrong type"
    assert err.exit_code == 2


def test_every_class_of_the_tree_is_a_povballoon_error_with_an_exit_code():
    classes = [c for c in vars(errors).values() if isinstance(c, type) and issubclass(c, Exception)]
    assert len(classes) >= 13
    for c in classes:
        assert issubclass(c, PovballoonError) and c.exit_code in (1, 2), c


def test_errors_survive_pickling():
    """Errors raised on Dask workers come back pickled."""
    err = RenderError("POV-Ray failed", frame=3, povray_lines=("Parse Error",))
    back = pickle.loads(pickle.dumps(err))
    assert str(back) == str(err) and back.frame == 3 and back.povray_lines == ("Parse Error",)
    located = pickle.loads(pickle.dumps(SolveError("x", loc=Loc("a", 1, 2), path="p")))
    assert str(located) == "a:1:2: p: x"


def test_the_cli_prints_a_located_error_as_a_diagnostic(monkeypatch, capsys):
    import argparse

    from povballoon import cli

    def fail(args):
        raise SolveError("the membrane solve failed", loc=Loc("m.yaml", 4, 9), path="balloons[0].physics")

    class Parser:
        def parse_args(self, argv):
            return argparse.Namespace(func=fail)

    monkeypatch.setattr(cli, "build_parser", Parser)
    assert cli.main(["report"]) == 2             # what the storyboard asks of the membrane: its error
    assert capsys.readouterr().err == "m.yaml:4:9: balloons[0].physics: the membrane solve failed\n"


def test_names_stay_importable_where_code_imports_them():
    from povballoon import cli, physics
    from povballoon.editor import document
    from povballoon.physics import solver
    from povballoon.render import farm
    from povballoon.storyboard import fonts, svg

    assert cli.UsageError is errors.UsageError
    assert solver.SolveError is physics.SolveError is errors.SolveError
    assert document.EditError is errors.EditError and document.SaveConflict is errors.SaveConflict
    assert document.InvalidStoryboard is errors.InvalidStoryboard
    assert farm.FarmError is errors.FarmError
    assert fonts.FontNotFound is errors.FontNotFound and svg.SvgError is errors.SvgError
