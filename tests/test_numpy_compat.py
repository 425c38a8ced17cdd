"""numpy 2's removed names in the student's process: the faithful ones resolve as numpy 1.x
meant them, once logged each; library code still gets numpy 2's answer; the others fail with a
line naming them and the numpy version the kit runs. Each case runs in a fresh interpreter,
since `install()` changes the numpy module of the process."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

import occugrid
from occugrid.numpy_compat import FAITHFUL, explain

KIT_FILE = str(Path(occugrid.__file__).with_name("library_code.py"))  # never written


def _run(code: str) -> subprocess.CompletedProcess[str]:
    prelude = "import numpy as np\nfrom occugrid import numpy_compat\nnumpy_compat.install()\n"
    return subprocess.run(
        [sys.executable, "-c", prelude + code], capture_output=True, text=True, check=True
    )


def test_faithful_names_resolve_as_numpy_1x_meant_them():
    done = _run(
        "import builtins\n"
        "assert np.PINF == np.inf and np.NINF == -np.inf and np.Inf == np.inf\n"
        "assert np.isnan(np.NaN) and np.float_ is np.float64 and np.complex_ is np.complex128\n"
        "assert np.int is builtins.int and np.float is builtins.float and np.str is builtins.str\n"
        "assert np.product([2, 3]) == 6 and np.alltrue([True]) and np.asfarray([1]).dtype == "
        "np.float64\n"
        "assert np.in1d([[1, 2], [3, 4]], [2, 3]).tolist() == [False, True, True, False]\n"
        "from numpy import PINF\n"
        "print(numpy_compat.used())\n"
    )
    names = ["PINF", "NINF", "Inf", "NaN", "float_", "complex_", "int", "float", "str"]
    names += ["product", "alltrue", "asfarray", "in1d"]
    # numpy before 2.4 still has in1d (deprecated): then the student's call gets numpy's own
    assert done.stdout == f"{[n for n in names if n not in vars(np)]}\n"


def test_each_name_is_logged_once_however_often_it_is_used():
    done = _run("for _ in range(1000):\n    x = np.PINF\n")
    assert done.stderr == (
        f"occugrid: np.PINF is not in numpy {np.__version__}; resolved as numpy 1.x meant it "
        "(np.inf)\n"
    )


def test_library_code_still_gets_numpy_2s_answer():
    done = _run(
        f"code = compile('found = hasattr(np, \"float_\")', {KIT_FILE!r}, 'exec')\n"
        "scope = {'np': np}\n"
        "exec(code, scope)\n"
        "print(scope['found'], numpy_compat.used())\n"
    )
    assert done.stdout == "False []\n"
    assert done.stderr == ""


def test_names_numpy_2_still_has_are_left_alone():
    done = _run("print(np.bool is np.bool_, np.inf, numpy_compat.used())\n")
    assert done.stdout == "True inf []\n"


def test_a_name_without_faithful_meaning_still_fails_and_is_explained():
    done = _run(
        "try:\n"
        "    from numpy.testing import run_module_suite\n"
        "except ImportError as exc:\n"
        "    print(numpy_compat.explain(exc))\n"
    )
    assert done.stdout == (
        f"numpy.testing.run_module_suite does not exist in numpy {np.__version__}, which the kit "
        "runs (code written for numpy 1.x may use names numpy 2 removed): use its numpy 2 "
        "replacement\n"
    )


def test_explain_names_numpy_2s_own_removal_message():
    removed = AttributeError("`np.mat` was removed in the NumPy 2.0 release. Use `np.asmatrix`.")
    assert explain(removed).startswith(f"numpy.mat does not exist in numpy {np.__version__}")
    assert explain(KeyError("x")) is None
    assert explain(AttributeError("'Mapping' object has no attribute 'radius'")) is None


# deprecated in numpy 2.0 and removed in 2.4: a numpy 2.0-2.3 (the newest on Python 3.10 is 2.2)
# still has them, and the student's code then calls numpy's own
REMOVED_IN_2_4 = {"in1d", "trapz"}


def test_every_faithful_name_is_one_numpy_2_lacks():
    still_there = {name for name in FAITHFUL if name in vars(np)}
    major_minor = tuple(int(part) for part in np.__version__.split(".")[:2])
    assert still_there == (REMOVED_IN_2_4 if major_minor < (2, 4) else set())


def test_the_berkeley_node_runs_with_numpy_1x_names_and_the_grade_says_so(tmp_path: Path):
    from grader.berkeley.grade import numpy_lines  # noqa: PLC0415
    from grader.berkeley.runs import RunSpec, run_berkeley_plan  # noqa: PLC0415
    from occugrid import paths  # noqa: PLC0415
    from occugrid.cli import main  # noqa: PLC0415

    bag = tmp_path / "lab.bag"
    assert main(["sim", "berkeley", "--duration", "2", "--out", str(bag)]) == 0
    launch = paths.template_solution("berkeley") / "launch" / "demo.launch"
    solution = Path(__file__).parent / "submissions" / "berkeley" / "numpy1_names.py"
    outcome = run_berkeley_plan(solution, [RunSpec("drive", bag, launch)], tmp_path / "out")
    assert outcome.problems == {}
    run = outcome.runs["drive"]
    assert (run.failure, run.numpy_names) == ("", ("float_",))
    assert run.grid is not None and run.grid.dtype == np.float64
    assert numpy_lines([run]) == [
        "Your code uses names numpy 2 removed: np.float_ (as np.float64). The kit (numpy "
        f"{np.__version__}) resolved them as numpy 1.x meant them; write the numpy 2 spelling "
        "to run anywhere."
    ]


def test_the_berkeley_runners_version_note_words_numpy_failures_as_explain_does():
    from occugrid.assignments.versions import library_version_note  # noqa: PLC0415

    tester = ImportError("cannot import name 'Tester' from 'numpy.testing' (/x/__init__.py)")
    assert library_version_note(tester) == f"; {explain(tester)}"
    assert library_version_note(tester).startswith(
        f"; numpy.testing.Tester does not exist in numpy {np.__version__}, which the kit runs"
    )
    assert library_version_note(AttributeError("'Mapping' object has no attribute 'x'")) == ""


def test_occugrid_run_resolves_them_as_the_grader_does_and_puts_numpy_back(tmp_path: Path, capsys):
    """`occugrid run` is the student's own process: numpy 1.x's names resolve there as in the
    grader's sandbox, for the run only (this test's process keeps numpy 2's numpy)."""
    from occugrid.cli import main  # noqa: PLC0415

    bag = tmp_path / "lab.bag"
    assert main(["sim", "berkeley", "--duration", "2", "--out", str(bag)]) == 0
    solution = Path(__file__).parent / "submissions" / "berkeley" / "numpy1_names.py"
    capsys.readouterr()
    hook = vars(np).get("__getattr__")  # another test's in-process capture may have installed one
    assert main(["run", "berkeley", str(bag), "--solution", str(solution), "--out",
                 str(tmp_path / "out")]) == 0  # fmt: skip
    printed = capsys.readouterr().err.splitlines()
    assert [line for line in printed if line.startswith("occugrid: np.")] == [
        f"occugrid: np.float_ is not in numpy {np.__version__}; resolved as numpy 1.x meant it "
        "(np.float64)"
    ]
    assert np.load(tmp_path / "out" / "map.npy").dtype == np.float64
    assert "float_" not in vars(np)
    assert vars(np).get("__getattr__") is hook  # numpy's module hook as it was before the run


def test_the_private_rand_resolves_as_numpy_1_17_defined_it():
    # numpy 1.17's numpy.testing._private.utils.rand: float64, shape `args`, filled element by
    # element from the standard library's random.random()
    done = _run(
        "from numpy.testing._private.utils import rand\n"
        "import random\n"
        "random.seed(5)\n"
        "a = rand(2, 3)\n"
        "random.seed(5)\n"
        "assert a.dtype == np.float64 and a.shape == (2, 3)\n"
        "assert a.ravel().tolist() == [random.random() for _ in range(6)]\n"
        "assert rand().shape == ()\n"
        "print(numpy_compat.used())\n"
    )
    assert done.stdout == "['numpy.testing._private.utils.rand']\n"
    assert done.stderr == (
        f"occugrid: numpy.testing._private.utils.rand is not in numpy {np.__version__}; resolved "
        "as numpy 1.17 defined it (write np.random.rand(*shape), or random.random())\n"
    )


def test_library_code_gets_no_private_rand():
    done = _run(
        "import numpy.testing._private.utils as utils\n"
        f"code = compile('found = hasattr(utils, \"rand\")', {KIT_FILE!r}, 'exec')\n"
        "scope = {'utils': utils}\n"
        "exec(code, scope)\n"
        "print(scope['found'], numpy_compat.used())\n"
    )
    assert done.stdout == "False []\n"


def test_the_berkeley_node_with_the_private_import_runs_sandboxed_and_the_grade_says_so(
    tmp_path: Path,
):
    from grader.berkeley.grade import numpy_lines  # noqa: PLC0415
    from grader.berkeley.runs import RunSpec, run_berkeley_plan  # noqa: PLC0415
    from occugrid import paths  # noqa: PLC0415
    from occugrid.cli import main  # noqa: PLC0415

    bag = tmp_path / "lab.bag"
    assert main(["sim", "berkeley", "--duration", "2", "--out", str(bag)]) == 0
    launch = paths.template_solution("berkeley") / "launch" / "demo.launch"
    solution = Path(__file__).parent / "submissions" / "berkeley" / "numpy1_private_rand.py"
    outcome = run_berkeley_plan(solution, [RunSpec("drive", bag, launch)], tmp_path / "out")
    assert outcome.problems == {}
    run = outcome.runs["drive"]
    assert (run.failure, run.numpy_names) == ("", ("numpy.testing._private.utils.rand",))
    assert run.grid is not None and run.grid.dtype == np.float64
    assert numpy_lines([run]) == [
        "Your code imports from numpy 1.x's private modules: numpy.testing._private.utils.rand "
        f"(write np.random.rand(*shape), or random.random()). The kit (numpy {np.__version__}) "
        "resolved them as numpy 1.17 defined them; numpy 1.24 and later (and ROS 1 on Debian, "
        "which runs 1.24) do not have them."
    ]
