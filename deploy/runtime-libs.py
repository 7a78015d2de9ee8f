"""Copies the shared libraries the binaries load, and that no package of the
base image provides, into DEST: the image's runtime stage then needs no
packages of its own (no apt lists, no -dev files, no compilers).

    runtime-libs.py BASE_PACKAGES DEST BINARY...

BASE_PACKAGES: the base image's packages, one per line (dpkg-query -W).

Debian's libtorch lists libraries as needed (DT_NEEDED) that it never calls:
OpenCV, FFmpeg and, through them, GDAL, codecs and GUI toolkits, about half
of what it pulls in. An entry is dropped (patchelf --remove-needed, on the
copy) when the libraries only it brings define no symbol that any library
left, or a binary, needs; everything else is kept. The process then loads
exactly the code it uses, and the Dockerfile checks that every binary
starts.
"""
import os
import re
import shutil
import subprocess
import sys
from typing import Dict, List, Set

# Defined by every shared object; never a reason to keep one.
LINKER_SYMBOLS = {"_init", "_fini", "_edata", "_end", "__bss_start"}


def run(*args: str) -> str:
    return subprocess.run(args, check=True, capture_output=True, text=True).stdout


def needed(path: str) -> List[str]:
    return re.findall(r"\(NEEDED\)\s+Shared library: \[(.+)\]", run("readelf", "-d", path))


def symbols(path: str, undefined: bool) -> Set[str]:
    """Dynamic symbols without their versions: defined ones, or undefined
    ones that must resolve (not weak)."""
    out = run("nm", "-D", "--undefined-only" if undefined else "--defined-only", path)
    names = set()
    for line in out.splitlines():
        parts = line.split()
        kind, name = (parts[0], parts[1]) if undefined else (parts[1], parts[2]) if len(parts) == 3 else ("", "")
        if not name or (undefined and kind in ("w", "v")):
            continue
        names.add(name.split("@")[0])
    return names - LINKER_SYMBOLS


def locations(binaries: List[str]) -> Dict[str, str]:
    """soname -> path of every library the binaries load, as the loader resolves them."""
    found = {}
    for line in run("ldd", *binaries).splitlines():
        m = re.match(r"\s*(\S+) => (/\S+)", line)
        if m:
            found[m.group(1)] = m.group(2)
        elif "not found" in line:
            sys.exit(f"runtime-libs.py: unresolved: {line.strip()}")
    return found


def owner(path: str) -> str:
    real = os.path.realpath(path)
    for candidate in (real, real.removeprefix("/usr"), "/usr" + real):
        out = subprocess.run(["dpkg-query", "-S", candidate], capture_output=True, text=True).stdout
        if out:
            return out.split(":")[0]
    return ""


def main() -> None:
    base_list, dest, binaries = sys.argv[1], sys.argv[2], sys.argv[3:]
    base = set(open(base_list).read().split())
    where = locations(binaries)
    nodes = binaries + sorted(where)
    path = {b: b for b in binaries} | where
    edges = {n: [d for d in needed(path[n]) if d in where] for n in nodes}
    defined = {n: symbols(path[n], False) for n in nodes}
    required = {n: symbols(path[n], True) for n in nodes}

    def reachable() -> Set[str]:
        seen, stack = set(), list(binaries)
        while stack:
            n = stack.pop()
            if n not in seen:
                seen.add(n)
                stack.extend(edges[n])
        return seen

    from_base = {n: owner(path[n]) in base for n in where}
    dropped: Dict[str, List[str]] = {}
    now = reachable()

    def try_drop(lib: str, deps: List[str]) -> bool:
        """Drops lib's entries for deps if what only they bring defines no
        symbol that the libraries left need."""
        nonlocal now
        for dep in deps:
            edges[lib].remove(dep)
        after = reachable()
        lost = now - after
        provided = set().union(*(defined[n] for n in lost)) if lost else set()
        wanted = set().union(*(required[n] for n in after))
        if lost and not (provided & wanted):
            dropped.setdefault(lib, []).extend(deps)
            now = after
            return True
        edges[lib].extend(deps)  # needed, or still loaded through another library
        return False

    # First, per library, every entry it takes no symbol from, at once: such
    # libraries often need each other (OpenCV's core calls GL, which only
    # its GUI module brings), so that none can go alone.
    for lib in sorted(n for n in now if n not in binaries):
        if lib in now:
            unused = [d for d in edges[lib] if not from_base[d] and not (required[lib] & defined[d])]
            if unused:
                try_drop(lib, unused)
    # Then one entry at a time, until none can go.
    changed = True
    while changed:
        changed = False
        for lib in sorted(n for n in now if n not in binaries):
            for dep in [d for d in edges[lib] if not from_base[d]]:
                if lib in now and try_drop(lib, [dep]):
                    changed = True

    os.makedirs(dest, exist_ok=True)
    copied = total = 0
    for soname in sorted(now - set(binaries)):
        if from_base[soname]:
            continue
        target = os.path.join(dest, soname)
        shutil.copyfile(path[soname], target)
        for dep in dropped.get(soname, []):
            run("patchelf", "--remove-needed", dep, target)
        copied += 1
        total += os.path.getsize(target)
    everything = sum(os.path.getsize(path[s]) for s in where if not from_base[s])
    print(f"runtime-libs.py: {copied} libraries, {total >> 20} MiB, into {dest} "
          f"(of {len(where)} libraries, {everything >> 20} MiB, that ldd lists)")
    for lib, deps in sorted(dropped.items()):
        print(f"runtime-libs.py: {lib}: dropped {len(deps)} needed entries it never uses: {', '.join(deps)}")


if __name__ == "__main__":
    main()
