#!/usr/bin/env python3
"""Checks the layer order: every `#include "dir/..."` of a layer's sources names a layer below
it, and every valverl_layer() call of the build links only layers below it.

    tools/check_layers.py [ROOT]

The order (docs/architecture.md) is LINKS below; the build states the same in each layer's
CMakeLists.txt (cmake/valverl_layer.cmake), where a wrong include does not compile. This check
names the file, the line and what the layer may include. Exit status 1 on any violation.
"""
import pathlib
import re
import sys

# layer -> the layers it links directly.
LINKS = {
    "core": [],
    "firmware_logic": [],
    "envs": ["core"],
    "agents": ["core", "firmware_logic"],
    "hardware": ["envs", "firmware_logic"],
    "study": ["envs", "agents"],
    "export": ["envs", "agents", "firmware_logic"],
    "cli": ["core", "envs", "agents", "hardware", "study", "export"],
}
# The folder an include names -> its layer.
FOLDER_LAYER = {
    "core": "core",
    "firmware": "firmware_logic",
    "envs": "envs",
    "agents": "agents",
    "hardware": "hardware",
    "study": "study",
    "export": "export",
    "cli": "cli",
}
# Source folders -> their layer. Tests, benchmarks and tools sit above every layer but the
# CLI's commands: they include library headers, never experiments/src.
SOURCES = {
    "core": "core",
    "firmware/logic": "firmware_logic",
    "firmware/protocol": "firmware_logic",
    "envs": "envs",
    "agents": "agents",
    "hardware": "hardware",
    "study": "study",
    "export": "export",
    "cli": "cli",
    "experiments/src": "cli",
}
ABOVE_ALL = ["tests", "benchmarks", "tools", "python"]
# LibTorch reaches these layers only (through agents).
TORCH = {"agents", "study", "export", "cli"}

INCLUDE = re.compile(r'^\s*#\s*include\s*"([^"/]+)/[^"]*"')
TORCH_INCLUDE = re.compile(r"^\s*#\s*include\s*<(torch|ATen|c10)/")


def below(layer):
    seen, todo = set(), list(LINKS[layer])
    while todo:
        d = todo.pop()
        if d not in seen:
            seen.add(d)
            todo += LINKS[d]
    return seen


def check_sources(root, errors):
    for folder, layer in SOURCES.items():
        allowed = below(layer) | {layer}
        for f in sorted((root / folder).rglob("*")):
            if f.suffix not in (".h", ".cpp", ".hpp", ".cc") or not f.is_file():
                continue
            rel = f.relative_to(root)
            for n, line in enumerate(f.read_text(errors="replace").splitlines(), 1):
                m = INCLUDE.match(line)
                if m and m.group(1) in FOLDER_LAYER:
                    used = FOLDER_LAYER[m.group(1)]
                    if used not in allowed:
                        errors.append(
                            f'{rel}:{n}: includes "{line.split(chr(34))[1]}" (layer {used}), but '
                            f"layer {layer} may include only {', '.join(sorted(allowed))}")
                elif m and m.group(1) == "experiments":
                    errors.append(f"{rel}:{n}: includes experiments/src, the CLI's commands: "
                                  "a command is not a library")
                if TORCH_INCLUDE.match(line) and layer not in TORCH:
                    errors.append(f"{rel}:{n}: includes LibTorch, which layer {layer} does not "
                                  f"link (only {', '.join(sorted(TORCH))} do)")
    for folder in ABOVE_ALL:
        for f in sorted((root / folder).rglob("*")):
            if f.suffix not in (".h", ".cpp", ".hpp", ".cc") or not f.is_file():
                continue
            for n, line in enumerate(f.read_text(errors="replace").splitlines(), 1):
                m = INCLUDE.match(line)
                if m and m.group(1) == "experiments":
                    errors.append(f"{f.relative_to(root)}:{n}: includes experiments/src, the "
                                  "CLI's commands: include the library's header instead")


CALL = re.compile(r"valverl_layer\(([^)]*)\)", re.S)
GLOBAL_INCLUDE = re.compile(r"^\s*include_directories\s*\(", re.M)


def check_build(root, errors):
    declared = {}
    files = [p for p in root.rglob("CMakeLists.txt") if "build" not in p.relative_to(root).parts]
    files += list((root / "cmake").glob("*.cmake"))
    for f in sorted(files):
        text = re.sub(r"#[^\n]*", "", f.read_text())
        rel = f.relative_to(root)
        if GLOBAL_INCLUDE.search(text):
            errors.append(f"{rel}: include_directories() makes headers reachable from every "
                          "layer; a layer's headers come through its target (valverl_layer)")
        for m in CALL.finditer(text):
            words = m.group(1).split()
            if not words or words[0] == "name":  # the function's own definition
                continue
            name, key, args = words[0], None, {}
            for w in words[1:]:
                if w in ("HEADERS", "SOURCES", "LAYERS", "LIBRARIES"):
                    key = w
                    args[key] = []
                elif key:
                    args[key].append(w)
            declared[name] = rel
            if name not in LINKS:
                if name != "tests":
                    errors.append(f"{rel}: valverl_layer({name}) is not a layer of "
                                  "tools/check_layers.py's order; add it there and to "
                                  "docs/architecture.md")
                continue
            for d in args.get("LAYERS", []):
                if d not in LINKS[name]:
                    errors.append(f"{rel}: layer {name} links {d}, but may link only "
                                  f"{', '.join(LINKS[name]) or 'no layer'}")
            torch = any("TORCH" in w for w in args.get("LIBRARIES", []))
            if torch and name != "agents":
                errors.append(f"{rel}: layer {name} links LibTorch; only agents does")
    for name in LINKS:
        if name not in declared:
            errors.append(f"no valverl_layer({name}) in the build")


def main():
    root = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else pathlib.Path(__file__).parents[1])
    errors = []
    check_sources(root, errors)
    check_build(root, errors)
    for e in errors:
        print("layer check: " + e, file=sys.stderr)
    if errors:
        print(f"layer check: {len(errors)} violation(s) of the layer order "
              "(docs/architecture.md)", file=sys.stderr)
        return 1
    print(f"layer check: {len(LINKS)} layers, includes and build in order")
    return 0


if __name__ == "__main__":
    sys.exit(main())
