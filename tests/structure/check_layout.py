#!/usr/bin/env python3
"""The tree's layout rules, checked on the sources (docs/design.md, "Layout"):

- no non-test C file over 900 lines, no function over 150 lines;
- tools/ holds at most a third of the non-test C lines (commands and benchmarks only);
- every C file of the tree is named in a meson.build next to it, and every source a meson.build
  names exists (no fs.exists() guards, no weak symbols to paper over a missing file).

Functions are found the way the code is written (clang-format style of the project): a line at
column 0 that ends a declarator with "(...)" and a "{" at column 0 on the same or the next
line opens a body that ends at the next "}" at column 0.
"""
import re
import sys
from pathlib import Path

MAX_FILE_LINES = 900
MAX_FUNC_LINES = 150
root = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).resolve().parents[2])
problems = []


def c_files():
    for p in sorted(root.rglob("*.[ch]")):
        rel = p.relative_to(root)
        if rel.parts[0] in ("tests",) or rel.parts[0].startswith("build") or rel.parts[0].startswith("."):
            continue
        yield rel


def functions(text):
    lines = text.split("\n")
    i = 0
    while i < len(lines):
        line = lines[i]
        if line and not line[0].isspace() and line[0] not in "#/*}{" and "(" in line \
                and not line.rstrip().endswith(";"):
            # the body opens at column 0 on this line or within the next few (wrapped parameters)
            j = i
            while j < len(lines) and j < i + 8 and not lines[j].startswith("{") and not lines[j].rstrip().endswith("{"):
                if lines[j].rstrip().endswith(";"):
                    break
                j += 1
            if j < len(lines) and (lines[j].startswith("{") or (j == i and line.rstrip().endswith("{") and "=" not in line)):
                k = j + 1
                while k < len(lines) and not lines[k].startswith("}"):
                    k += 1
                m = re.search(r"([A-Za-z_][A-Za-z0-9_]*)\s*\(", line)
                yield (m.group(1) if m else line.strip()), i + 1, k - i + 1
                i = k
        i += 1


total = 0
tools = 0
for rel in c_files():
    text = (root / rel).read_text(errors="replace")
    n = text.count("\n")
    total += n
    if rel.parts[0] == "tools":
        tools += n
    if rel.suffix == ".c":
        if n > MAX_FILE_LINES:
            problems.append(f"{rel}: {n} lines (at most {MAX_FILE_LINES})")
        for name, line, length in functions(text):
            if length > MAX_FUNC_LINES:
                problems.append(f"{rel}:{line}: {name}() is {length} lines (at most {MAX_FUNC_LINES})")
    if "__attribute__((weak))" in text or "#pragma weak" in text:
        problems.append(f"{rel}: a weak symbol")

if total and tools * 3 > total:
    problems.append(f"tools/ holds {tools} of {total} non-test C lines, more than a third")

# every C source beside a meson.build is named in it, every quoted name in it exists
for mb in sorted(root.rglob("meson.build")):
    rel = mb.relative_to(root)
    if rel.parts[0].startswith("build") or rel.parts[0].startswith("."):
        continue
    text = mb.read_text()
    if "fs.exists" in text:
        problems.append(f"{rel}: fs.exists() guard")
    named = set(re.findall(r"'([A-Za-z0-9_./-]+\.c)'", text))
    for name in named:
        # a name may be joined to a folder in the file (svc / 'main.c'): any file below counts
        if not (mb.parent / name).exists() and not any(mb.parent.rglob(Path(name).name)):
            problems.append(f"{rel}: names {name}, which does not exist")
    tests_named = set(re.findall(r"'([a-z0-9_]+)'", text)) if rel.parts[0] == "tests" else set()
    for c in sorted(mb.parent.glob("*.c")):
        stem = c.stem[5:] if c.stem.startswith("test_") else None
        if c.name in named or (stem and stem in tests_named) or f"'{c.name}'" in text:
            continue
        problems.append(f"{c.relative_to(root)}: not named in {rel}")

for p in problems:
    print("layout:", p)
print(f"layout: {total} non-test C lines, tools/ {tools} ({100.0 * tools / max(total, 1):.1f} %), "
      f"{len(problems)} problem(s)")
sys.exit(1 if problems else 0)
