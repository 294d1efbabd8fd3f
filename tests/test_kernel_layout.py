"""Where numba kernels that call each other live (`cogmap_env.compiling`, issue 19): a kernel
calls kernels of its own file or of its own stage folder, never of another folder. Read from
the source with `ast`: every ``@numba.njit`` function of the package and the kernels it calls
by a name imported from another module of the package.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "cogmap_env"


def _is_kernel(node: ast.AST) -> bool:
    return isinstance(node, ast.FunctionDef) and any(
        "njit" in ast.unparse(d) or "numba.jit" in ast.unparse(d) for d in node.decorator_list
    )


def _parse() -> dict[str, tuple[dict[str, ast.FunctionDef], dict[str, tuple[str, str]]]]:
    """module -> ({kernel name: node}, {local name: (module, name) imported from the package})."""
    out = {}
    for path in sorted(ROOT.rglob("*.py")):
        parts = ["cogmap_env", *path.relative_to(ROOT).with_suffix("").parts]
        module = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        tree = ast.parse(path.read_text(), str(path))
        kernels = {n.name: n for n in ast.walk(tree) if _is_kernel(n)}
        imported = {
            alias.asname or alias.name: (node.module, alias.name)
            for node in ast.walk(tree)
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("cogmap_env")
            for alias in node.names
        }
        out[module] = (kernels, imported)
    return out


def _folder(module: str) -> str:
    """The stage folder of a module ("" for the package root's files)."""
    parts = module.split(".")[1:]
    is_package = (ROOT.joinpath(*parts) / "__init__.py").exists()
    return parts[0] if parts and (is_package or len(parts) > 1) else ""


def kernel_calls() -> list[tuple[str, str]]:
    """(caller, callee) of every call from a kernel to a kernel of another module."""
    modules = _parse()
    calls = []
    for module, (kernels, imported) in modules.items():
        for name, node in kernels.items():
            for call in ast.walk(node):
                if not (isinstance(call, ast.Call) and isinstance(call.func, ast.Name)):
                    continue
                source = imported.get(call.func.id)
                if source and source[1] in modules.get(source[0], ({}, {}))[0]:
                    calls.append((f"{module}.{name}", f"{source[0]}.{source[1]}"))
    return calls


def test_the_scan_sees_the_known_cross_file_calls():
    assert ("cogmap_env.sim.sonar._scan", "cogmap_env.sim.raycast.cast_ray") in kernel_calls()


def test_kernels_call_kernels_of_their_own_folder_only():
    across = [
        f"{caller} -> {callee}"
        for caller, callee in kernel_calls()
        if _folder(caller.rpartition(".")[0]) != _folder(callee.rpartition(".")[0])
    ]
    assert not across, "kernels calling another folder's kernels:\n" + "\n".join(across)


def test_a_changed_folder_drops_its_cached_kernels(tmp_path: Path) -> None:
    """`compiling.drop_stale_kernels` on a package of real files: a folder's cached kernels go
    when one of its files changes, and only that folder's."""
    from cogmap_env.compiling import drop_stale_kernels

    pkg = tmp_path / "pkg"
    for folder in (pkg, pkg / "sim", pkg / "metric"):
        (folder / "__pycache__").mkdir(parents=True)
        (folder / "__init__.py").write_text("")
        (folder / "kernels.py").write_text("def kernel():\n    return 1\n")
    cached = {
        f: f / "__pycache__" / "kernels.kernel-1.py311.nbi" for f in (pkg / "sim", pkg / "metric")
    }
    drop_stale_kernels(pkg)  # first run: digests written
    for path in cached.values():
        path.write_bytes(b"cache")
    assert drop_stale_kernels(pkg) == [] and all(p.exists() for p in cached.values())
    (pkg / "sim" / "kernels.py").write_text("def kernel():\n    return 2\n")
    assert drop_stale_kernels(pkg) == [pkg / "sim"]
    assert not cached[pkg / "sim"].exists() and cached[pkg / "metric"].exists()
