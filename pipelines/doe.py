#!/usr/bin/env python3
"""doe.py — the bookkeeping of a design-of-experiment study run by pipelines/doe.mk.

  doe.py cases NAME=V1,V2,... [NAME=...]      the cases of a full factorial, one per line
  doe.py cases --csv FILE                     the cases of a CSV (a header of parameter
                                              names, one row of values per case)
  doe.py collect --cases-dir DIR --done FILE -o results.csv --json results.json
                [--passed results_passed.csv] CASE...
                                              one row per case: its parameters, passed or
                                              failed (and why), and the figures of its
                                              tools' reports (pipelines/report_summary.py);
                                              --passed: the rows of the cases that passed
  doe.py summary results.json                 "N/M cases passed", and which failed and why;
                                              exit 1 when any did

A case is named from its parameters, NAME-VALUE joined by '_' in the order given
(holes-7_depth-0.5), so its folder says what it is and Make can take the values
back out of the name. Names are letters and digits; values letters, digits and
'.', '+', '-'. Bad parameters exit 2 with the reason.
"""
import csv
import glob
import json
import os
import re
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import report_summary  # noqa: E402  (beside this file)

NAME = re.compile(r"^[A-Za-z][A-Za-z0-9]*$")
VALUE = re.compile(r"^[A-Za-z0-9.+-]+$")


def fail(message, code=2):
    print("doe: " + message, file=sys.stderr)
    sys.exit(code)


def case_name(names, values):
    for n in names:
        if not NAME.match(n):
            fail("parameter name %r: use letters and digits only (it becomes part of the case folders' names)" % n)
    for v in values:
        if not VALUE.match(v):
            fail("parameter value %r: use letters, digits and . + - only (no spaces, '_' or '/')" % v)
    return "_".join("%s-%s" % (n, v) for n, v in zip(names, values))


def factorial(specs):
    names, levels = [], []
    for spec in specs:
        if "=" not in spec:
            fail("%r: give each parameter as NAME=V1,V2,..." % spec)
        name, values = spec.split("=", 1)
        vals = [v for v in values.split(",") if v != ""]
        if not vals:
            fail("parameter %s has no values" % name)
        if name in names:
            fail("parameter %s is given twice" % name)
        names.append(name)
        levels.append(vals)
    if not names:
        fail("no parameters: set PARAMS and each parameter's values, or CASES_CSV")
    cases = [[]]
    for vals in levels:
        cases = [c + [v] for c in cases for v in vals]
    return [case_name(names, c) for c in cases]


def from_csv(path):
    try:
        with open(path, newline="") as f:
            rows = [r for r in csv.reader(f) if any(x.strip() for x in r)]
    except OSError as e:
        fail("cannot read %s: %s" % (path, e.strerror))
    if len(rows) < 2:
        fail("%s needs a header of parameter names and at least one row" % path)
    names = [x.strip() for x in rows[0]]
    out = []
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(names):
            fail("%s line %d has %d values for %d parameters" % (path, i, len(row), len(names)))
        out.append(case_name(names, [x.strip() for x in row]))
    if len(set(out)) != len(out):
        fail("%s lists a case twice" % path)
    return out


def parameters(case):
    """The (name, value) pairs of a case's name."""
    pairs = []
    for part in case.split("_"):
        name, _, value = part.partition("-")
        pairs.append((name, value))
    return pairs


def number(text):
    try:
        return float(text) if re.search(r"[.eE]", text) else int(text)
    except ValueError:
        return text


def collect(cases_dir, done, cases):
    rows = []
    for case in cases:
        folder = os.path.join(cases_dir, case)
        row = {"case": case}
        for name, value in parameters(case):
            row[name] = number(value)
        passed = os.path.exists(os.path.join(folder, done))
        row["passed"] = passed
        reason = ""
        if not passed:
            failed = os.path.join(folder, "failed.txt")
            if os.path.exists(failed):
                with open(failed) as f:
                    reason = f.read().strip()
            else:
                reason = "not run (or stopped before its first step finished)"
        row["failure"] = reason
        reports = report_summary.load(sorted(glob.glob(os.path.join(folder, "*.json"))), strict=False)
        try:
            row.update(report_summary.figures(reports))
        except (KeyError, TypeError) as e:
            row["failure"] = (reason + "; " if reason else "") + "a report lacks %s" % e
        rows.append(row)
    return rows


def columns_of(rows):
    columns = []
    for row in rows:
        for k in row:
            if k not in columns:
                columns.append(k)
    return columns


def write_csv(rows, path, columns):
    tmp = path + ".tmp"
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for row in rows:
            w.writerow(["" if row.get(k) is None else row.get(k, "") for k in columns])
    os.replace(tmp, path)


def write_tables(rows, csv_path, json_path):
    write_csv(rows, csv_path, columns_of(rows))
    tmp = json_path + ".tmp"
    with open(tmp, "w") as f:
        json.dump({"cases": rows}, f, indent=1)
        f.write("\n")
    os.replace(tmp, json_path)


def summary(json_path):
    with open(json_path) as f:
        rows = json.load(f)["cases"]
    passed = [r for r in rows if r["passed"]]
    print("%d/%d cases passed" % (len(passed), len(rows)))
    for r in rows:
        if not r["passed"]:
            print("  FAILED %s: %s" % (r["case"], r["failure"]))
    return 0 if len(passed) == len(rows) else 1


def main(argv):
    if len(argv) < 2 or argv[1] in ("-h", "--help"):
        print(__doc__.strip())
        return 0 if len(argv) >= 2 else 2
    cmd, args = argv[1], argv[2:]
    if cmd == "cases":
        names = from_csv(args[1]) if args[:1] == ["--csv"] and len(args) == 2 else factorial(args)
        print("\n".join(names))
        return 0
    if cmd == "collect":
        opts, cases = {}, []
        i = 0
        while i < len(args):
            if args[i] in ("--cases-dir", "--done", "-o", "--json", "--passed") and i + 1 < len(args):
                opts[args[i]] = args[i + 1]
                i += 2
            else:
                cases.append(args[i])
                i += 1
        missing = [k for k in ("--cases-dir", "--done", "-o", "--json") if k not in opts]
        if missing:
            fail("collect needs " + ", ".join(missing))
        rows = collect(opts["--cases-dir"], opts["--done"], cases)
        write_tables(rows, opts["-o"], opts["--json"])
        if "--passed" in opts:
            write_csv([r for r in rows if r["passed"]], opts["--passed"], columns_of(rows))
        return 0
    if cmd == "summary" and len(args) == 1:
        return summary(args[0])
    fail("unknown command %r (cases, collect, summary; --help)" % cmd)


if __name__ == "__main__":
    sys.exit(main(sys.argv))
