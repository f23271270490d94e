"""The numba compiles recorded by numba_compile_record (docs/testing.md, "Measured: numba compiles").

    PYTHONPATH=benchmarks/numba_compiles NBPROF_DIR=/tmp/nbc python -m pytest -q -n 2 -p no:cacheprovider
    python benchmarks/numba_compiles/report.py /tmp/nbc [--signatures]

Per phri kernel: how many signatures it compiled for, how many compiles in how many processes, and their seconds
(its own; in brackets with the kernels compiled inside it); with ``--signatures`` each signature of a kernel that
compiled for more than one (``f32[2A,ro]``: float32, 2-d, strided, read-only).
"""
import collections
import glob
import json
import re
import sys


def short(types: str) -> str:
    def array(m):
        return f"{m.group(1).replace('float', 'f').replace('int', 'i')}[{m.group(2)}{m.group(3)}" \
               f"{',ro' if m.group(4) == 'True' else ''}]"
    s = re.sub(r"Array\((\w+), (\d), '(\w)', (True|False), aligned=True\)", array, types)
    return s.replace("float64", "f8").replace("int64", "i8")


def main(folder: str, signatures: bool) -> None:
    rows = [r for p in glob.glob(folder + "/compile_*.json") for r in json.load(open(p))]
    phri = [r for r in rows if r[0].startswith("phri.")]
    per_process = collections.defaultdict(float)
    for r in rows:
        if r[7] == 0:
            per_process[r[5]] += r[1]
    print(f"{len(phri)} compiles of phri kernels ({sum(r[2] for r in phri):.1f} s), {len(rows)} in all; "
          f"seconds of compile per process: {sorted((round(v, 1) for v in per_process.values()), reverse=True)}")
    kernels = collections.defaultdict(lambda: collections.defaultdict(list))
    for r in phri:
        kernels[r[0]][short(r[4])].append(r)
    print("| kernel | signatures | compiles (processes) | s own (with inner) |\n|---|---|---|---|")
    for name, sigs in sorted(kernels.items(), key=lambda kv: -sum(r[2] for rs in kv[1].values() for r in rs)):
        rs = [r for v in sigs.values() for r in v]
        print(f"| {name[5:]} | {len(sigs)} | {len(rs)} ({len({r[5] for r in rs})}) | "
              f"{sum(r[2] for r in rs):.1f} ({sum(r[1] for r in rs):.1f}) |")
    if signatures:
        for name, sigs in kernels.items():
            if len(sigs) > 1:
                print(name)
                for sig, rs in sigs.items():
                    print(f"    {len(rs)}x {sum(r[2] for r in rs):.1f} s: {sig}")


if __name__ == "__main__":
    main(sys.argv[1], "--signatures" in sys.argv)
