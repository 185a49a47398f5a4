#!/usr/bin/env python3
"""Lists the C++ functions longer than a limit (the project allows none over 80 lines outside tests).

usage: scripts/function_lengths.py [--max 80] [PATH ...]   (default: envs motion_data trainer)

A function is a brace block opened at namespace or class scope whose head has a parameter list (lambdas and
blocks inside a function count toward it). Its length is the lines from the head's first line to the closing
brace. A function whose head or the line before it carries "long-function:" with a reason is listed apart,
as an exception a reviewer agreed to. Exit status 1 when any other function is over the limit.
"""
import argparse
import os
import re
import sys

SCOPE_WORDS = re.compile(r"^\s*(?:template\s*<[^{]*>\s*)?(namespace|class|struct|union|enum)\b")


def strip(text):
    """The text with comments, string and character literals blanked (newlines kept)."""
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif text.startswith('R"', i):
            m = re.match(r'R"([^(\s]*)\(', text[i:])
            if not m:
                out.append(c)
                i += 1
                continue
            end = ")" + m.group(1) + '"'
            j = text.find(end, i + m.end())
            j = n if j < 0 else j + len(end)
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c in "\"'":
            j = i + 1
            while j < n and text[j] != c and text[j] != "\n":
                j += 2 if text[j] == "\\" else 1
            out.append(" " * (min(j + 1, n) - i))
            i = j + 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


def functions(path):
    """(name, first line, last line, exempt) of each function defined in the file."""
    raw = open(path, encoding="utf-8", errors="replace").read()
    raw_lines = raw.split("\n")
    # Comments and literals blanked, then preprocessor lines (with their continuations).
    lines, cont = strip(raw).split("\n"), False
    for k, l in enumerate(lines):
        if cont or l.lstrip().startswith("#"):
            cont = l.rstrip().endswith("\\")
            lines[k] = ""
    text = "\n".join(lines)
    found = []
    stack = []  # per open brace: "scope" (namespace/class/...), or "body" (a function or anything inside one)
    head_start = 0  # where the text since the last ; { } at scope level begins
    line = 1
    for i, c in enumerate(text):
        if c == "\n":
            line += 1
        elif c == "{":
            in_body = any(s[0] == "body" for s in stack)
            head = text[head_start:i]
            if in_body:
                stack.append(("inner", 0, ""))
            elif SCOPE_WORDS.match(head) or "(" not in head or re.search(r"=\s*$", head) or head.strip().endswith(","):
                stack.append(("scope", 0, ""))
            else:
                lead = head[: len(head) - len(head.lstrip())]
                first = line - head[len(lead):].count("\n")
                name = re.findall(r"([~\w:]+)\s*\(", head)
                stack.append(("body", first, name[0] if name else "?"))
            head_start = i + 1
        elif c == "}":
            if stack:
                kind, first, name = stack.pop()
                if kind == "body":
                    context = "\n".join(raw_lines[max(0, first - 2) : first + 1])
                    found.append((name, first, line, "long-function:" in context))
            head_start = i + 1
        elif c == ";" and not any(s[0] in ("body", "inner") for s in stack):
            head_start = i + 1
    return found


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--max", type=int, default=80)
    ap.add_argument("paths", nargs="*", default=["envs", "motion_data", "trainer"])
    a = ap.parse_args()
    over, exempt = [], []
    for root in a.paths:
        files = [root] if os.path.isfile(root) else [
            os.path.join(d, f) for d, _, fs in os.walk(root) for f in fs if f.endswith((".cc", ".h"))]
        for f in sorted(files):
            for name, first, last, ok in functions(f):
                length = last - first + 1
                if length > a.max:
                    (exempt if ok else over).append((length, f"{f}:{first}", name))
    for length, where, name in sorted(over, reverse=True):
        print(f"{length:5d}  {where}  {name}")
    for length, where, name in sorted(exempt, reverse=True):
        print(f"{length:5d}  {where}  {name}  (exempt: long-function comment)")
    print(f"{len(over)} function(s) over {a.max} lines, {len(exempt)} exempt", file=sys.stderr)
    return 1 if over else 0


if __name__ == "__main__":
    sys.exit(main())
