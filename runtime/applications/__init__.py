"""The applications: the `numerla` command line (`cli`), the paper's experiment (`experiment`,
`numerla reproduce`), the benchmarks (`bench`), `numerla conform` (`conform`) and the mutation
study of `numerla verify` (`mutation`).
"""
