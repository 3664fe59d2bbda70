# Local hooks: they call the ruff that `pip install -e ".[dev]"` installs (no hook repositories
# to fetch). `pre-commit install` once, then every commit is linted and formatted.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check --fix
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format
        entry: ruff format
        language: system
        types: [python]
