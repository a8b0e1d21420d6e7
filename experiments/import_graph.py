"""The package's import graph, read statically (imports inside functions included): modules and
lines, internal imports and how many sit inside functions, the import circles (strongly
connected components of more than one module), the longest modules and functions.

    python experiments/import_graph.py [--package lrt_cl] [--json]
"""
import argparse
import ast
import json
import os
import sys


def _module_name(package_dir: str, path: str) -> str:
    rel = os.path.relpath(path, os.path.dirname(package_dir))[:-3].replace(os.sep, ".")
    return rel[: -len(".__init__")] if rel.endswith(".__init__") else rel


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def imports_of(package_dir: str) -> dict:
    """module -> list of (imported module, line, inside a function)."""
    root = os.path.basename(package_dir.rstrip(os.sep))
    mods = {}
    for folder, _, files in os.walk(package_dir):
        for f in sorted(files):
            if f.endswith(".py"):
                path = os.path.join(folder, f)
                mods[_module_name(package_dir, path)] = path
    graph = {}
    for mod, path in mods.items():
        tree = ast.parse(open(path).read())
        edges = []

        def visit(node, in_function):
            for child in ast.iter_child_nodes(node):
                inner = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
                if isinstance(child, ast.Import):
                    edges.extend((a.name, child.lineno, inner) for a in child.names if a.name.split(".")[0] == root)
                elif isinstance(child, ast.ImportFrom):
                    target = _resolve(mod, path.endswith("__init__.py"), child)
                    if target.split(".")[0] == root:
                        for a in child.names:
                            sub = f"{target}.{a.name}"
                            edges.append((sub if sub in mods else target, child.lineno, inner))
                visit(child, inner)
        visit(tree, False)
        # one edge per imported module per statement (`from . import a, b` is two, `from .x import a, b` one)
        graph[mod] = sorted({(t, line, inner) for t, line, inner in edges if t in mods and t != mod})
    return graph


def circles(graph: dict) -> list:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in {t for t, _, _ in graph[v]}:
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))
    sys.setrecursionlimit(10000)
    for v in graph:
        if v not in index:
            strong(v)
    return sorted(out, key=len, reverse=True)


def sizes(package_dir: str) -> tuple[list, list]:
    """(module, lines) and (module.function, lines), longest first."""
    mods, funcs = [], []
    for folder, _, files in os.walk(package_dir):
        for f in files:
            if f.endswith(".py"):
                path = os.path.join(folder, f)
                text = open(path).read()
                name = _module_name(package_dir, path)
                mods.append((name, text.count("\n")))
                for node in ast.walk(ast.parse(text)):
                    if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                        funcs.append((f"{name}.{node.name}", node.end_lineno - node.lineno + 1))
    return sorted(mods, key=lambda m: -m[1]), sorted(funcs, key=lambda f: -f[1])


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--package", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "lrt_cl"))
    p.add_argument("--json", action="store_true")
    a = p.parse_args(argv)
    pkg = os.path.normpath(a.package)
    graph = imports_of(pkg)
    mods, funcs = sizes(pkg)
    edges = [e for es in graph.values() for e in es]
    report = dict(modules=len(graph), lines=sum(n for _, n in mods), internal_imports=len(edges),
                  function_level_imports=sum(1 for e in edges if e[2]), circles=circles(graph),
                  over_400_lines=[m for m in mods if m[1] > 400], over_60_lines=[f for f in funcs if f[1] > 60])
    if a.json:
        print(json.dumps(report, indent=1))
        return 0
    print(f"{report['modules']} modules, {report['lines']} lines; {report['internal_imports']} internal imports, "
          f"{report['function_level_imports']} inside functions")
    for c in report["circles"]:
        print(f"circle of {len(c)}: {', '.join(c)}")
    print("modules over 400 lines:", ", ".join(f"{m} ({n})" for m, n in report["over_400_lines"]) or "none")
    print("functions over 60 lines:", ", ".join(f"{f} ({n})" for f, n in report["over_60_lines"]) or "none")
    return 0


if __name__ == "__main__":
    sys.exit(main())
