#!/usr/bin/python3
"""Validates dtfcn's JSON output against client/output.schema.json.

    check_output.py SCHEMA RECORD FILE   every line of FILE is a RECORD ("take", "job_event", ...)
    check_output.py SCHEMA --schema      SCHEMA is a valid draft 2020-12 schema

Each line is checked against the record's definition and against the whole
schema's oneOf (a line matches exactly one record). Prints the first error
with its line number and exits 1.
"""
import json
import sys

import jsonschema


def main():
    schema_path, record = sys.argv[1], sys.argv[2]
    with open(schema_path) as f:
        schema = json.load(f)
    jsonschema.Draft202012Validator.check_schema(schema)
    if record == "--schema":
        return 0
    if record not in schema["$defs"]:
        sys.exit(f"{schema_path} has no record '{record}'")
    whole = jsonschema.Draft202012Validator(schema)
    one = jsonschema.Draft202012Validator({**schema, "oneOf": [{"$ref": f"#/$defs/{record}"}]})
    with open(sys.argv[3]) as f:
        lines = [line for line in f if line.strip()]
    if not lines:
        sys.exit(f"{sys.argv[3]}: no records")
    for number, line in enumerate(lines, 1):
        try:
            value = json.loads(line)
        except json.JSONDecodeError as e:
            sys.exit(f"{sys.argv[3]}:{number}: not JSON: {e}")
        for validator in (one, whole):
            error = jsonschema.exceptions.best_match(validator.iter_errors(value))
            if error is not None:
                path = "/".join(str(p) for p in error.absolute_path)
                sys.exit(f"{sys.argv[3]}:{number}: not a {record} record at '{path}': {error.message[:300]}")
    print(f"{len(lines)} {record} record(s) valid")
    return 0


if __name__ == "__main__":
    sys.exit(main())
