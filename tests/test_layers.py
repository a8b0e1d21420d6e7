"""The package is layers: each subpackage imports only those before it (LAYERS), no import
closes a circle, and the few imports inside functions and lookups by module name are the ones
listed here, each with its reason (docs/architecture.md).  Read from the syntax tree, imports
inside functions included, by experiments/import_graph.py (no device needed)."""
import ast
import importlib.util
import pathlib

import lrt_cl

PACKAGE = pathlib.Path(lrt_cl.__file__).parent
ROOT = PACKAGE.parent

#: the layers, lowest first: a module may import its own layer's modules and those of lower ones
LAYERS = ("core", "opencl", "programs", "references", "mcmc", "study", "report", "cli")

#: the internal imports inside functions, (importer, imported): why each is not at the top
FUNCTION_IMPORTS = {
    ("lrt_cl", "lrt_cl.report.plotting"): "plot_results loads matplotlib on first use, not on `import lrt_cl`",
}

#: modules of a higher layer named by a string and imported (or read) at run time, (module, the
#: name): a lookup by string is no import statement, so the graph does not see it; these are the
#: ones there are.  (The probe starts its child, and the CLI imports its commands, by name too,
#: within their own layers.)
STRING_LOOKUPS = {
    ("lrt_cl.opencl.probe_child", "lrt_cl.mcmc.probe_workloads"):
        "the child imports the family's workload (the chains, the sampler: layers above the engine)",
    ("lrt_cl.opencl.probe", "lrt_cl.mcmc.probe_workloads"): "read, not imported: the verdict's key hashes its code",
    ("lrt_cl.opencl.probe", "lrt_cl.programs.chains"): "read, not imported: the verdict's key hashes the chains",
    ("lrt_cl.opencl.probe", "lrt_cl.programs.schedules"): "read, not imported: the verdict's key hashes the launches",
    ("lrt_cl.opencl.probe", "lrt_cl.programs.layout"): "read, not imported: the verdict's key hashes it",
    ("lrt_cl.opencl.probe", "lrt_cl.programs.lobe_sampler"): "read, not imported: the verdict's key hashes the sampler",
    ("lrt_cl.opencl.probe", "lrt_cl.programs.integrand"): "read, not imported: the verdict's key hashes the integrand",
    ("lrt_cl.opencl.probe", "lrt_cl.references.quadrature"): "read, not imported: the verdict's key hashes the rule",
}


def _import_graph():
    spec = importlib.util.spec_from_file_location("import_graph", ROOT / "experiments" / "import_graph.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


GRAPH_TOOL = _import_graph()


def layer_of(module: str) -> int:
    """The layer index of a module; the package itself (the public API) is above them all."""
    parts = module.split(".")
    return len(LAYERS) if len(parts) == 1 else LAYERS.index(parts[1])


def upward(graph: dict) -> list:
    """The imports that go up a layer, or into the package's own __init__ (the public API)."""
    return [f"{a} imports {b} (line {line})" for a, edges in graph.items() for b, line, _ in edges
            if b == "lrt_cl" or layer_of(b) > layer_of(a)]


def test_every_module_is_in_a_layer():
    graph = GRAPH_TOOL.imports_of(str(PACKAGE))
    for module in graph:
        parts = module.split(".")
        assert module == "lrt_cl" or parts[1] in LAYERS, module


def test_no_import_goes_up_a_layer():
    assert upward(GRAPH_TOOL.imports_of(str(PACKAGE))) == []


def test_no_import_closes_a_circle():
    assert GRAPH_TOOL.circles(GRAPH_TOOL.imports_of(str(PACKAGE))) == []


def test_the_imports_inside_functions_are_the_listed_ones():
    graph = GRAPH_TOOL.imports_of(str(PACKAGE))
    inside = {(a, b) for a, edges in graph.items() for b, _, in_function in edges if in_function}
    assert inside == set(FUNCTION_IMPORTS)


def test_the_lookups_by_name_are_the_listed_ones():
    """Every string of the package that names a module of a higher layer (or "module:name" in
    one) is a listed lookup."""
    modules = set(GRAPH_TOOL.imports_of(str(PACKAGE)))
    found = set()
    for path in PACKAGE.rglob("*.py"):
        importer = GRAPH_TOOL._module_name(str(PACKAGE), str(path))
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                target = node.value.split(":")[0]
                if target in modules and target != "lrt_cl" and layer_of(target) > layer_of(importer):
                    found.add((importer, target))
    assert found == set(STRING_LOOKUPS)


def test_a_planted_upward_import_fails_the_layers():
    graph = GRAPH_TOOL.imports_of(str(PACKAGE))
    graph["lrt_cl.core.scene"] = graph["lrt_cl.core.scene"] + [("lrt_cl.mcmc.run", 1, True)]
    assert upward(graph) == ["lrt_cl.core.scene imports lrt_cl.mcmc.run (line 1)"]


def test_a_planted_circle_is_found():
    graph = GRAPH_TOOL.imports_of(str(PACKAGE))
    graph["lrt_cl.core.errors"] = graph["lrt_cl.core.errors"] + [("lrt_cl.core.scene", 1, False)]
    assert GRAPH_TOOL.circles(graph) == [["lrt_cl.core.errors", "lrt_cl.core.scene"]]


#: the kernels' folders, lowest first (docs/architecture.md): scene -> path -> constraints -> step
KERNEL_FOLDERS = ("lib", "model", "chain", "entry")


def test_the_kernels_include_only_their_own_folder_and_those_before_it():
    import re
    kernels = ROOT / "kernels"
    bad = []
    for path in sorted(kernels.rglob("*")):
        if path.suffix not in (".cl", ".h"):
            continue
        folder = path.relative_to(kernels).parts[0]
        assert folder in KERNEL_FOLDERS, path
        assert (path.suffix == ".cl") == (folder == "entry"), f"{path}: only entry/ holds built files (.cl)"
        for target in re.findall(r'^#include "([^"]+)"', path.read_text(), flags=re.M):
            if not (kernels / target).is_file():
                bad.append(f"{path.relative_to(kernels)} includes {target}, which is not in kernels/")
            elif KERNEL_FOLDERS.index(target.split("/")[0]) > KERNEL_FOLDERS.index(folder) or target.startswith("entry/"):
                bad.append(f"{path.relative_to(kernels)} includes {target}")
    assert bad == []
