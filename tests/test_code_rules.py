"""Rules of the code's structure, checked on its syntax tree (no device needed)."""
import ast
import pathlib

import lrt_cl

PACKAGE = pathlib.Path(lrt_cl.__file__).parent

#: the only functions that turn a variant's name into a Variant (variants.get_variant): the entry
#: points -- the CLI, the Python API, a record loaded from a file, a child process's arguments.
#: Everything inward takes the Variant (or a StepBuild) it was given.
ENTRY_POINTS = {
    "cli": None,                                  # the whole CLI package
    "mcmc.run_config": {"RunSpec.__post_init__", "RunConfig.from_json"},
    "study.sweep_params": {"SweepParams.__post_init__"},
    "study.bench": {"run_bench"},
    "study.planner": {"plan"},
    "mcmc.probe_workloads": {"_chains_workload"},
    "study.device_check": {"_child"},
    "study.jax_peer": {"JaxChains.__init__"},
}


def _calls_by_function(tree, name):
    """(qualified name of the enclosing function, line) of each call of `name`."""
    found = []

    def visit(node, scope):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                visit(child, scope + [child.name])
                continue
            if isinstance(child, ast.Call):
                f = child.func
                called = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else None
                if called == name:
                    found.append((".".join(scope), child.lineno))
            visit(child, scope)
    visit(tree, [])
    return found


def test_variant_names_are_resolved_only_at_the_entry_points():
    offenders = []
    for path in sorted(PACKAGE.rglob("*.py")):
        module = ".".join(path.relative_to(PACKAGE).with_suffix("").parts)
        allowed = ENTRY_POINTS.get(module, ENTRY_POINTS.get(module.split(".")[0], set()))
        for where, line in _calls_by_function(ast.parse(path.read_text()), "get_variant"):
            if allowed is not None and where not in allowed:
                offenders.append(f"lrt_cl/{path.relative_to(PACKAGE)}:{line} in {where or '<module>'}")
    assert not offenders, "get_variant called inside the package: " + "; ".join(offenders)


def test_the_rule_sees_a_call_where_it_is_not_allowed():
    tree = ast.parse("def inner(name):\n    return get_variant(name)\nclass A:\n    def f(self):\n"
                     "        return variants.get_variant('full')\n")
    assert _calls_by_function(tree, "get_variant") == [("inner", 2), ("A.f", 5)]


def test_importing_lrt_cl_leaves_matplotlib_alone():
    import subprocess
    import sys
    code = "import lrt_cl, sys; assert 'matplotlib' not in sys.modules, 'matplotlib imported'"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=str(PACKAGE.parent))


def test_chains_takes_at_most_ten_parameters():
    import inspect

    from lrt_cl.programs.chains import Chains
    params = inspect.signature(Chains.__init__).parameters
    assert len(params) - 1 <= 10, list(params)
    assert not any(p.kind in (p.VAR_KEYWORD, p.VAR_POSITIONAL) for p in params.values())


def test_a_misspelt_build_switch_is_refused_and_a_new_one_is_named():
    import pytest

    from lrt_cl.core.build_switches import NewSwitch
    from lrt_cl.core.errors import UsageError
    from lrt_cl.core.scene import Scene
    from lrt_cl.opencl.kernel_build import scene_header
    with pytest.raises(UsageError, match="unknown build switch 'LRT_WIDHT'"):
        scene_header(Scene.cell(100, 0.25), "f64", {"LRT_WIDHT": 16})
    assert "#define LRT_TRIAL 1" in scene_header(Scene.cell(100, 0.25), "f64", {NewSwitch("LRT_TRIAL"): 1})


def test_every_build_switch_is_read_by_a_kernel():
    from lrt_cl.core.build_switches import SWITCHES
    from lrt_cl.opencl.kernel_sources import kernel_dir
    text = "".join(p.read_text() for p in pathlib.Path(kernel_dir()).rglob("*") if p.suffix in (".cl", ".h"))
    import re
    assert [s for s in SWITCHES if not re.search(rf"\b{s}\b", text)] == []
