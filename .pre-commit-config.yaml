# `pre-commit install` once (pre-commit is in the `dev` extra); the hooks run the project's own
# ruff and mypy from .venv (scripts/setup dev), so they match scripts/lint exactly.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: ruff-format
        name: ruff format
        entry: .venv/bin/ruff format --check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: mypy
        name: mypy (the package)
        entry: .venv/bin/mypy
        language: system
        pass_filenames: false
        files: ^python/
      - id: lint-imports
        name: import layers
        entry: .venv/bin/lint-imports --no-cache
        language: system
        pass_filenames: false
        files: ^python/
