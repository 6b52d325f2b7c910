# The checkers .ci/run runs after the tests, here before each commit:
#   pip install pre-commit && pre-commit install
# Local hooks use the tools pinned in the test extras (pip install -e '.[test]').
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: ruff check quadtune tests benchmarks
        language: system
        pass_filenames: false
        types: [python]
      - id: ruff-format
        name: ruff format --check
        entry: ruff format --check quadtune tests benchmarks
        language: system
        pass_filenames: false
        types: [python]
      - id: mypy
        name: mypy
        entry: mypy
        language: system
        pass_filenames: false
        types: [python]
      - id: lint-imports
        name: lint-imports (layer contracts)
        entry: lint-imports
        language: system
        pass_filenames: false
        types: [python]
      - id: mkdocs
        name: mkdocs build --strict (the manual)
        entry: mkdocs build --strict --quiet
        language: system
        pass_filenames: false
        files: ^(docs/|mkdocs\.yml$|README\.md$)
