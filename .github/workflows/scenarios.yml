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

      # a broken scenario stops the job here with file:line:col messages (and annotations)
      - name: Validate scenarios and sweeps
        run: dpctl validate scenarios/

      # GITHUB_ACTIONS makes failed criteria ::error annotations at their YAML line;
      # GITHUB_STEP_SUMMARY gets a Markdown table of the verdicts
      - name: Run scenarios
        run: >-
          dpctl run scenarios/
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
