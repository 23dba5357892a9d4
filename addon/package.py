"""Builds the installable add-on zip: addon/drape_blender with Drape's Python package and the
compiled core inside it (as drape_blender/drape) and the viewport's GLSL (drape_blender/shaders).

    python addon/package.py OUT.zip
"""
import pathlib
import sys
import zipfile

ROOT = pathlib.Path(__file__).resolve().parent.parent


def files(folder: pathlib.Path):
    for path in sorted(folder.rglob("*")):
        if path.is_file() and "__pycache__" not in path.parts and path.suffix not in (".pyc", ".tmp-drape"):
            yield path


def main(out: str) -> None:
    addon, package, shaders = ROOT / "addon" / "drape_blender", ROOT / "python" / "drape", ROOT / "shaders"
    for module in ("_core", "_image"):
        if not list(package.glob(f"{module}*.so")):
            sys.exit(f"{package}: no compiled {module} module; run `make build` first")
    target = pathlib.Path(out)
    target.parent.mkdir(parents=True, exist_ok=True)
    partial = target.with_suffix(".zip.partial")
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as z:
        for path in files(addon):
            z.write(path, pathlib.Path("drape_blender") / path.relative_to(addon))
        for path in files(package):
            z.write(path, pathlib.Path("drape_blender") / "drape" / path.relative_to(package))
        for path in sorted(shaders.glob("*.glsl")):
            z.write(path, pathlib.Path("drape_blender") / "shaders" / path.name)
    partial.replace(target)
    print(f"wrote {target}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "build/drape-blender.zip")
