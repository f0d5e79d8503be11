"""The package's folders are the pipeline's stages, and imports only run down it.

Every ``import`` in ``povballoon/`` — at module level or inside a function —
is read with :mod:`ast` and resolved to the stage it names.  A stage may import
from itself and from the stages before it in :data:`STAGES`, never from one
after it; so there is no import cycle between stages and a newcomer can read
the pipeline from ``ls povballoon/``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "povballoon"

#: The stages, first to last.  One entry per top-level module or folder of the
#: package; names on one row share a rank.  geometry is pure maths (arrays in,
#: arrays out) that the loader's own section checks use, so it comes before
#: the storyboard; design runs the physics of a whole storyboard backwards (it
#: writes a storyboard), so it comes after every stage a frame goes through;
#: pipeline.py and cli.py compose the stages.  memo.py (stage results keyed by
#: their inputs) serves every stage; the workspace sits between the render
#: pipeline and the commands (cli.py, the editor).
STAGES: list[tuple[str, ...]] = [
    ("errors", "atomic", "progress", "digests", "lazy", "memo"),
    ("geometry",),
    ("storyboard",),
    ("deform",),
    ("physics",),
    ("look",),
    ("scene",),
    ("render",),
    ("output",),
    ("design",),
    ("pipeline",),
    ("workspace",),
    ("editor",),
    ("cli", "__main__", "__init__"),
]
RANK = {name: rank for rank, names in enumerate(STAGES) for name in names}


def stage_of_file(path: Path) -> str:
    rel = path.relative_to(PACKAGE)
    return rel.parts[0].removesuffix(".py")


def _module_of(path: Path) -> list[str]:
    rel = path.relative_to(PACKAGE).with_suffix("")
    parts = ["povballoon", *rel.parts]
    return parts[:-1] if parts[-1] == "__init__" else parts


def imported_stages(path: Path) -> list[tuple[int, str]]:
    """(line, stage) of every povballoon stage that ``path`` imports."""
    here = _module_of(path)
    package = here if path.name == "__init__.py" else here[:-1]
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        targets: list[list[str]] = []
        if isinstance(node, ast.Import):
            targets = [alias.name.split(".") for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)]
                module = base + (node.module.split(".") if node.module else [])
            else:
                module = node.module.split(".")
            # `from povballoon import render` names a stage by the imported name
            targets = ([module + [alias.name] for alias in node.names]
                       if module == ["povballoon"] else [module])
        for target in targets:
            if target[0] == "povballoon" and len(target) > 1:
                out.append((node.lineno, target[1]))
    return out


def python_files() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)


def test_every_module_is_in_a_known_stage():
    unknown = sorted({stage_of_file(p) for p in python_files()} - set(RANK))
    assert not unknown, f"add these to STAGES in tests/test_layout.py (and the README tree): {unknown}"


@pytest.mark.parametrize("path", python_files(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_run_down_the_pipeline(path):
    own = stage_of_file(path)
    upward = [f"{path.relative_to(PACKAGE.parent)}:{line}: {own} imports {stage} (a later stage)"
              for line, stage in imported_stages(path)
              if stage in RANK and RANK[stage] > RANK[own]]
    assert not upward, "\n".join(upward)


def test_the_checker_sees_an_upward_import(tmp_path, monkeypatch):
    """The rule can fail: a geometry module importing the scene is caught."""
    fake = tmp_path / "povballoon"
    (fake / "geometry").mkdir(parents=True)
    bad = fake / "geometry" / "bad.py"
    bad.write_text("def f():\n    from ..scene.emit import environment\n    from povballoon import render\n")
    monkeypatch.setattr(__import__(__name__), "PACKAGE", fake)
    assert [s for _, s in imported_stages(bad)] == ["scene", "render"]


def test_readme_tree_names_every_stage():
    readme = (PACKAGE.parent / "README.md").read_text(encoding="utf-8")
    tree = readme.split("<!-- layout -->")[1]
    missing = [name for name in RANK if (PACKAGE / name).is_dir() and f"{name}/" not in tree]
    assert not missing, f"README's layout tree lacks {missing}"



def _imported_by(code: str) -> list[str]:
    """Which of the costly modules a fresh interpreter has imported after ``code``."""
    import subprocess
    import sys

    costly = ("scipy.sparse", "scipy.interpolate", "ipctk", "jinja2", "povballoon.physics.motion",
              "povballoon.physics.twisting", "povballoon.physics.step")
    probe = f"import sys\n{code}\nprint(' '.join(m for m in {costly!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True,
                         cwd=PACKAGE.parent)
    return out.stdout.split()


def test_reading_stored_states_imports_no_solver():
    """A command that reads what is stored (``report`` after a ``render``) imports the stages but
    not the integrator, ipctk, scipy.sparse or Jinja: they cost it ~0.4 s of its ~1 s (issue 18's
    second command, bench/run.py section 7).  Where a storyboard needs them, they are imported."""
    assert _imported_by("import povballoon.output.report, povballoon.workspace") == []
    assert _imported_by("from povballoon.physics.membrane import Membrane") == []
    from_dynamics = _imported_by("from povballoon.storyboard import load\n"
                                 "from povballoon.scene.build import FrameBuilder\n"
                                 "b = FrameBuilder(load('specs/helium.yaml'))\n"
                                 "b.moves(b.storyboard.balloons[0]) and b.motion_system()")
    assert {"ipctk", "povballoon.physics.motion", "scipy.sparse"} <= set(from_dynamics)


def test_a_membrane_s_set_up_imports_no_scipy_interpolate():
    """The sweep's moduli and thickness go through ``geometry.splines.pchip`` (numpy, scipy's bits):
    importing scipy.interpolate was ~0.5 s of a membrane's ~0.8 s set-up before its first frame."""
    imported = _imported_by("from povballoon.storyboard import load\n"
                            "from povballoon.scene.build import FrameBuilder\n"
                            "b = FrameBuilder(load('specs/membrane.yaml'))\n"
                            "b.physics(b.storyboard.balloons[0])")
    assert "scipy.interpolate" not in imported


def test_a_lazy_module_is_imported_at_its_first_attribute():
    out = _imported_by("from povballoon.lazy import lazy_module\n"
                       "sp = lazy_module('scipy.sparse')\n"
                       "assert 'scipy.sparse' not in sys.modules\n"
                       "assert sp.csr_matrix is __import__('scipy.sparse').sparse.csr_matrix")
    assert "scipy.sparse" in out


def _exception_classes(path: Path, known: set[str] = frozenset()) -> list[tuple[int, str]]:
    """(line, name) of every public class in ``path`` deriving from an exception: a base
    named ``...Error`` / ``...Exception`` or one of ``known``."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
            bases = [ast.unparse(b).rsplit(".", 1)[-1] for b in node.bases]
            if any(b.endswith(("Error", "Exception")) or b in known for b in bases):
                out.append((node.lineno, node.name))
    return out


def test_one_exception_tree_in_errors():
    """Every error a user can see is defined in errors.py, one tree under PovballoonError;
    private control-flow signals (``_Stop``) may live where they are raised."""
    from povballoon import errors

    errors_py = PACKAGE / "errors.py"
    tree = {name for _, name in _exception_classes(errors_py)}
    tree |= {name for _, name in _exception_classes(errors_py, tree)}
    assert {"StoryboardError", "RenderError", "SolveError", "UsageError", "FolderBusy"} <= tree
    for name in tree:
        assert issubclass(getattr(errors, name), errors.PovballoonError), name
    elsewhere = [f"{p.relative_to(PACKAGE.parent)}:{line}: class {name}"
                 for p in python_files() if p != errors_py
                 for line, name in _exception_classes(p, tree)]
    assert not elsewhere, "define exceptions in povballoon/errors.py:\n" + "\n".join(elsewhere)


def test_the_exception_check_sees_a_class_outside_errors(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("class Oops(ValueError):\n    pass\nclass Busy(SolveError):\n    pass\n"
                   "class _Signal(Exception):\n    pass\n")
    assert _exception_classes(bad, {"SolveError"}) == [(1, "Oops"), (3, "Busy")]
