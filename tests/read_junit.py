#!/usr/bin/env python3
"""Read a JUnit XML file with junitparser (the parser CI test reporters' tooling uses) and
print one line per test case: SUITE<TAB>CASE<TAB>RESULT<TAB>MESSAGE, RESULT one of pass,
failure, skipped, error; then a line `totals TESTS FAILURES ERRORS SKIPPED` from the
document's attributes. Exits 2 when junitparser is missing, 1 when the file does not parse.

Usage: read_junit.py FILE.xml
"""

import sys


def main(argv):
    if len(argv) != 2:
        print(f"usage: {argv[0]} FILE.xml", file=sys.stderr)
        return 2
    try:
        from junitparser import Error, Failure, JUnitXml, Skipped
    except ImportError as e:
        print(f"read_junit.py: cannot import junitparser in {sys.executable} ({e}); "
              "install with: .venv/bin/pip install junitparser", file=sys.stderr)
        return 2
    try:
        xml = JUnitXml.fromfile(argv[1])
    except Exception as e:  # junitparser raises lxml/ElementTree errors of several kinds
        print(f"read_junit.py: {argv[1]} does not parse: {e}", file=sys.stderr)
        return 1
    for suite in xml:
        for case in suite:
            kind, message = "pass", ""
            for r in case.result:
                if isinstance(r, Failure):
                    kind = "failure"
                elif isinstance(r, Error):
                    kind = "error"
                elif isinstance(r, Skipped):
                    kind = "skipped"
                message = (r.message or "").replace("\t", " ").replace("\n", " ")
            print(f"{suite.name}\t{case.name}\t{kind}\t{message}")
    print(f"totals {xml.tests} {xml.failures} {xml.errors} {xml.skipped}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
