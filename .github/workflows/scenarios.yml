# Gate on the project's scenarios: every file must be valid, every criterion must pass.
# Exit codes of dpctl: 0 all passed, 1 a criterion failed, 2 invalid input, 3 internal error.
name: scenarios

on:
  push:
  pull_request:
  workflow_dispatch:

permissions:
  contents: read
  checks: write         # the JUnit report below publishes a check run
  pull-requests: write  # ... and comments on pull requests

# The compiled kernel (numba's cache) lives in DPCTL_CACHE_DIR; actions/cache keeps it between
# jobs and runs, keyed on the kernel's source and the numba version, so a gating job does not
# pay the half-minute compile each time.
env:
  DPCTL_CACHE_DIR: ~/.cache/dpctl-ci   # dpctl and actions/cache both expand the ~

jobs:
  scenarios:
    runs-on: ubuntu-latest
    timeout-minutes: 30
    steps:
      - uses: actions/checkout@v4

      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
          cache: pip

      - name: Install dpctl
        run: python -m pip install .

      - name: Versions for the kernel cache key
        id: versions
        run: |
          python -c "import numba; print(f'numba={numba.__version__}')" >> "$GITHUB_OUTPUT"
          python -c "import sys; print(f'python={sys.version_info[0]}.{sys.version_info[1]}')" >> "$GITHUB_OUTPUT"

      - name: Kernel cache
        uses: actions/cache@v4
        with:
          path: ${{ env.DPCTL_CACHE_DIR }}
          key: dpctl-kernel-${{ runner.os }}-py${{ steps.versions.outputs.python }}-numba${{ steps.versions.outputs.numba }}-${{ hashFiles('dpctl/core/**') }}

      - name: Show the kernel cache
        run: dpctl cache

      # a broken scenario stops the job here with file:line:col messages (and annotations)
      - name: Validate scenarios and sweeps
        run: dpctl validate scenarios/

      # GITHUB_ACTIONS makes failed criteria ::error annotations at their YAML line;
      # GITHUB_STEP_SUMMARY gets a Markdown table of the verdicts
      - name: Run scenarios
        run: >-
          dpctl run scenarios/paper/
          --junit results.xml --json results.json --out logs/ --quiet

      - name: Upload results and logs
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: dpctl-results
          path: |
            results.xml
            results.json
            logs/
          if-no-files-found: ignore

      - name: Test report
        if: always()
        uses: mikepenz/action-junit-report@v4
        with:
          report_paths: results.xml
          check_name: dpctl scenarios
          include_passed: true
          detailed_summary: true

  # the project's own CI: a fresh clone and venv, the README's two commands in order, the gates
  ci:
    runs-on: ubuntu-latest
    timeout-minutes: 60
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: .ci/run
        run: bash .ci/run
