"""`python -m numerla_dsl.schema`: regenerate the shipped ruleset.schema.json from the IR."""

from numerla_dsl.schema import write_schema

print(f"wrote {write_schema()}")
